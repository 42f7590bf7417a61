FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY solver ./solver
COPY server ./server
COPY web ./web
COPY examples ./examples
# the distributed extra: the image also runs Dask workers (docker run cmech dask worker tcp://HOST:8786)
RUN pip install --no-cache-dir ".[distributed]"
# compile the numba kernels into the image (site-packages/solver/__pycache__), so that a container's first solve
# only loads them; a small solve checks the installed editor, examples and solver together (run from / so that
# the installed package is the one imported, not the source copy in /app)
RUN cd / && python -c "import solver, solver.dynamics as d, solver.batch as b; solver.warm_up(); d.warm_up_dynamics(); \
b.warm_up_batch(); \
print(solver.solve('/app/examples/ch5_ex2_sixbar.json').status)"
EXPOSE 8000 8001
# the editor at :8000 (API docs at /docs), the viser 3D view at :8001
CMD ["cmech", "serve", "--host", "0.0.0.0", "--port", "8000"]
