# TourPref web app image (used by docker-compose.yml). The repository is installed editable so the app finds
# templates/, static/, migrations/ and alembic.ini next to app/. The product only: the developer tooling
# (tools/: local servers, throw-away PostgreSQL, screenshots), benchmarks/ and tests/ stay out of the image.
FROM python:3.11-slim
WORKDIR /srv/tourpref
COPY pyproject.toml README.md alembic.ini ./
COPY core core
COPY app app
COPY templates templates
COPY static static
COPY migrations migrations
RUN pip install --no-cache-dir -e .
# Compile the planning and posterior kernels into the image (core/__pycache__/numba-<source hash>), so a
# container's first start loads them instead of compiling.
RUN python -c "import core; core.warm_up()"
ENV TOURPREF_DATA_DIR=/data
VOLUME /data
EXPOSE 8000
CMD ["tourpref", "serve", "--host", "0.0.0.0", "--port", "8000"]
