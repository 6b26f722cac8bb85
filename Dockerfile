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
#              (PIP_INDEX_URL, PIP_EXTRA_INDEX_URL and PIP_CERT are passed through as build
#              arguments, for a mirror or a TLS-intercepting proxy).
ARG BASE=python:3.12-slim

# ---- build: wheels for the project and its dependencies, installed into a venv ----------------
FROM ${BASE} AS build
ARG WHEELHOUSE=""
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
ARG PIP_CERT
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
        "$pip" wheel --wheel-dir "$wheels" "/src[reservations]"; \
    fi; \
    "$pip" install --no-index --find-links "$wheels" --only-binary=:all: "corridor[reservations]"; \
    "$pip" uninstall --yes pip setuptools wheel >/dev/null 2>&1 || true; \
    rm -rf /tmp/wheels; \
    site=$(/opt/corridor/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'); \
    find "$site" -mindepth 2 -type d -name tests -prune -exec rm -rf {} +; \
    find /opt/corridor -name '__pycache__' -type d -prune -exec rm -rf {} +; \
    /opt/corridor/bin/python -c "import corridor.service.cli, psycopg"

# ---- runtime: the venv, a non-root user, a warm numba cache ------------------------------------
FROM ${BASE} AS runtime
ARG UID=10001
# LLVM CPU model the numba kernels are compiled for. "generic" (x86-64 baseline) makes the cache
# built here valid on any x86-64 host, so a container is ready in seconds wherever it runs. A CPU
# name (e.g. znver3, skylake-avx512) tunes the kernels for that model; another model then compiles
# again at its first start.
ARG NUMBA_CPU_NAME=generic
ENV PATH=/opt/corridor/bin:$PATH \
    NUMBA_CACHE_DIR=/opt/corridor/numba-cache \
    NUMBA_CPU_NAME=${NUMBA_CPU_NAME} \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    CORRIDOR_LISTEN=tcp/[::]:7447
# (python3 here is still the base image's: an official Python image's pip goes, the runtime has no use for it)
RUN (python3 -m pip uninstall --yes --root-user-action=ignore pip setuptools wheel >/dev/null 2>&1 || true) \
 && groupadd --system --gid "$UID" corridor \
 && useradd --system --uid "$UID" --gid corridor --home-dir /var/lib/corridor --create-home \
        --shell /usr/sbin/nologin corridor
COPY --from=build /opt/corridor /opt/corridor
# Warm-up: `corridor warm` compiles every numba kernel into NUMBA_CACHE_DIR (the map kernels, each
# algorithm and a request with an obstacle on the default plant, 13 -> 19; a plan that times out while its
# kernels compile is tried again), then the sources are byte-compiled. The cache stays writable by
# the service user (a host with another CPU model adds its entries).
RUN set -eu; \
    mkdir -p "$NUMBA_CACHE_DIR"; \
    corridor warm --from 13 --to 19 --obstacle 40,39,0.3; \
    python3 -m compileall -q /opt/corridor >/dev/null; \
    chown -R corridor:corridor "$NUMBA_CACHE_DIR"
USER corridor
WORKDIR /var/lib/corridor
# 7447: Zenoh. 9464: Prometheus metrics, only when CORRIDOR_METRICS_PORT=9464 is set; they bind to
# the container's loopback unless CORRIDOR_METRICS_HOST says otherwise (0.0.0.0 to let a scraper on
# the container network in; docs/container.md, docs/security.md: the endpoint has no authentication).
EXPOSE 7447/tcp 9464/tcp
# Healthy while the service answers its health key: `corridor health` on the loopback equivalent
# of the first CORRIDOR_LISTEN endpoint (or CORRIDOR_HEALTH_CONNECT when set), for any plant it
# serves (or CORRIDOR_HEALTH_PLANT).
HEALTHCHECK --interval=15s --timeout=10s --start-period=60s --retries=3 \
    CMD ep="${CORRIDOR_HEALTH_CONNECT:-}"; \
        if [ -z "$ep" ]; then \
            l="${CORRIDOR_LISTEN%%,*}"; l="${l#[}"; l="${l#\"}"; l="${l%]}"; l="${l%\"}"; l="${l%%#*}"; \
            h="${l#*/}"; h="${h%:*}"; \
            case "$h" in "[::]"|0.0.0.0|"") h=127.0.0.1 ;; esac; \
            ep="${l%%/*}/$h:${l##*:}"; \
        fi; \
        exec corridor health --connect "$ep" --plant-id "${CORRIDOR_HEALTH_PLANT:-*}" --no-multicast --timeout 5
STOPSIGNAL SIGTERM
ENTRYPOINT ["corridor", "serve"]
CMD []
