# corridor planning service image. See docs/container.md for build/run commands and settings.
#
#   docker build -t corridor .
#   docker run --rm -p 7447:7447 corridor
#
# Build arguments:
#   BASE       base image providing python3 (>= 3.11) with the venv module; the default is the
#              official Python image, a plain Debian image with the distribution's python3 and
#              python3-venv works too.
#   WHEELHOUSE folder in the build context holding every wheel (the project's and its
#              dependencies'); when set, the build installs from it with --no-index and needs no
#              network. When empty, the build stage downloads dependencies from the package index
#              (PIP_INDEX_URL / PIP_EXTRA_INDEX_URL are passed through as build arguments).
ARG BASE=python:3.12-slim

# ---- build: wheels for the project and its dependencies, installed into a venv ----------------
FROM ${BASE} AS build
ARG WHEELHOUSE=""
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore \
    PYTHONDONTWRITEBYTECODE=1
WORKDIR /src
COPY . /src
RUN set -eu; \
    python3 -m venv /opt/corridor; \
    pip=/opt/corridor/bin/pip; \
    if [ -n "$WHEELHOUSE" ]; then \
        wheels="/src/$WHEELHOUSE"; \
    else \
        wheels=/tmp/wheels; \
        "$pip" wheel --only-binary=:all: --wheel-dir "$wheels" setuptools wheel; \
        "$pip" wheel --wheel-dir "$wheels" /src; \
    fi; \
    "$pip" install --no-index --find-links "$wheels" --only-binary=:all: corridor; \
    "$pip" uninstall --yes pip setuptools wheel >/dev/null 2>&1 || true; \
    rm -rf /tmp/wheels; \
    site=$(/opt/corridor/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'); \
    find "$site" -mindepth 2 -type d -name tests -prune -exec rm -rf {} +; \
    find /opt/corridor -name '__pycache__' -type d -prune -exec rm -rf {} +; \
    /opt/corridor/bin/python -c "import corridor.service.cli"

# ---- runtime: the venv, a non-root user, a warm numba cache ------------------------------------
FROM ${BASE} AS runtime
ARG UID=10001
# Numba's on-disk cache, filled at build time by the warm-up below and readable by the user.
ENV PATH=/opt/corridor/bin:$PATH \
    NUMBA_CACHE_DIR=/opt/corridor/numba-cache \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1
RUN groupadd --system --gid "$UID" corridor \
 && useradd --system --uid "$UID" --gid corridor --home-dir /var/lib/corridor --create-home \
        --shell /usr/sbin/nologin corridor
COPY --from=build /opt/corridor /opt/corridor
RUN set -eu; \
    mkdir -p "$NUMBA_CACHE_DIR"; \
    corridor --help >/dev/null; \
    python3 -m compileall -q /opt/corridor >/dev/null; \
    chown -R corridor:corridor "$NUMBA_CACHE_DIR"
USER corridor
WORKDIR /var/lib/corridor
EXPOSE 7447/tcp
STOPSIGNAL SIGTERM
ENTRYPOINT ["corridor"]
CMD ["--help"]
