# EXAMPLE deployment: one Zenoh router (the official eclipse/zenoh image) and three corridor
# planner instances that connect to it as peers. A fleet manager connects to the router; its
# client spreads plan requests over the instances' liveliness tokens and retries once on another
# one (docs/fleet.md); the instances share one plan cache and the fleet state over the router.
#
# This file is an example for a normal Docker host; it is not run by CI (the project's machines
# have no Docker engine - scripts/container-smoke builds and runs the image itself there).
# See docs/container.md.
#
#   docker compose up --build -d
#   corridor request --connect tcp/127.0.0.1:7447 --from 13 --to 19    # via the router
#   corridor state set --connect tcp/127.0.0.1:7447 --block C3         # every planner avoids C3
#   zenoh --mode client --connect tcp/127.0.0.1:7447 liveliness get -k 'corridor/*/service/*'
#   docker compose logs -f planner-a
#   open http://127.0.0.1:9090/targets                                 # Prometheus scraping the planners
#   docker compose down       # SIGTERM: each planner drains its in-flight requests, then exits
#
# Use the same Zenoh version for the router as the eclipse-zenoh Python package in the image.

x-planner: &planner
  build: .
  image: corridor:latest
  restart: unless-stopped
  depends_on:
    - zenoh-router
    - postgres
  # The service drains for up to CORRIDOR_DRAIN_TIMEOUT (10 s) after SIGTERM.
  stop_grace_period: 20s
  # To serve your own plant, mount the folder with the plant file and its map, and name it:
  # volumes:
  #   - ./plants:/plants:ro
  # and add CORRIDOR_PLANTS: /plants/line1.yaml to the environment. A Zenoh JSON5 file
  # (TLS, access control, ...) mounts the same way, named by CORRIDOR_ZENOH_CONFIG.

x-planner-env: &planner-env
  CORRIDOR_MODE: peer
  CORRIDOR_CONNECT: tcp/zenoh-router:7447
  CORRIDOR_LISTEN: tcp/[::]:7447
  # Docker bridge networks do not carry multicast: everyone names the router instead.
  CORRIDOR_MULTICAST_SCOUTING: "false"
  CORRIDOR_LOG_LEVEL: info
  # Prometheus metrics on :9464 of the compose network only (no `ports:` publishes them); the
  # prometheus service below scrapes them. The endpoint has no authentication (docs/security.md).
  CORRIDOR_METRICS_PORT: "9464"
  CORRIDOR_METRICS_HOST: 0.0.0.0
  # The planners share one reservations store (timed, reserved plans: docs/fleet.md); the image
  # installs the `reservations` extra (psycopg 3). Change the password for a real site.
  CORRIDOR_RESERVATIONS: postgresql://corridor:corridor@postgres:5432/corridor

services:
  zenoh-router:
    image: eclipse/zenoh:${ZENOH_VERSION:-1.10.2}
    restart: unless-stopped
    command: ["--config", "/etc/zenoh/router.json5"]
    volumes:
      - ./scripts/zenoh-router.json5:/etc/zenoh/router.json5:ro
    ports:
      - "7447:7447/tcp"
    environment:
      RUST_LOG: info

  # The shared reservations store: its exclusion constraint refuses overlapping windows whichever
  # planner asks (docs/fleet.md, "Reservations store"). Only the host's loopback reaches it.
  postgres:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: corridor
      POSTGRES_PASSWORD: corridor
      POSTGRES_DB: corridor
    volumes:
      - reservations:/var/lib/postgresql/data
    ports:
      - "127.0.0.1:5432:5432/tcp"

  planner-a:
    <<: *planner
    environment:
      <<: *planner-env
      CORRIDOR_INSTANCE_ID: planner-a

  planner-b:
    <<: *planner
    environment:
      <<: *planner-env
      CORRIDOR_INSTANCE_ID: planner-b

  planner-c:
    <<: *planner
    environment:
      <<: *planner-env
      CORRIDOR_INSTANCE_ID: planner-c

  # Prometheus scraping the three planners' metrics (deploy/prometheus.yml); its UI only on the
  # host's loopback.
  prometheus:
    image: prom/prometheus:${PROMETHEUS_VERSION:-v2.53.4}
    restart: unless-stopped
    depends_on:
      - planner-a
      - planner-b
      - planner-c
    command: ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.path=/prometheus"]
    volumes:
      - ./deploy/prometheus.yml:/etc/prometheus/prometheus.yml:ro
    ports:
      - "127.0.0.1:9090:9090/tcp"

volumes:
  reservations:
