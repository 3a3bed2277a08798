# rodpump: Redis + MinIO (the wells' models) + API + workers.   cp .env.example .env && docker compose up --build
# More workers (here or on other machines against the same Redis and MinIO):  docker compose up --scale worker=4
# More API containers (each on its own ephemeral host port; `docker compose port --index N api 8000`
# names it):  docker compose up --scale api=3
# Sizes (defaults below; set them in .env): REDIS_MAXMEMORY, REDIS_MEMORY_LIMIT, REDIS_CPUS,
# MINIO_MEMORY_LIMIT, MINIO_CPUS, API_PROCESSES, API_MEMORY_LIMIT, API_CPUS, WORKER_MEMORY_LIMIT, WORKER_CPUS.
# Limits are `mem_limit` and `cpus`: `docker compose up` applies them without swarm.
services:
  redis:
    image: redis:7.2.7-alpine
    # the password comes from the environment (or .env beside this file); compose refuses to start without one.
    # maxmemory with noeviction: a full Redis refuses writes (the API answers 503 redis_full) and drops nothing.
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "everysec",
              "--maxmemory", "${REDIS_MAXMEMORY:-1gb}", "--maxmemory-policy", "noeviction", "--save", "",
              "--requirepass", "${REDIS_PASSWORD:?set REDIS_PASSWORD in .env (openssl rand -hex 32)}"]
    environment:
      REDISCLI_AUTH: ${REDIS_PASSWORD}  # the health check's redis-cli authenticates with it
    volumes:
      - redis-data:/data
    # above maxmemory: the rewrite of the append-only file forks, and its copy-on-write pages count too
    mem_limit: ${REDIS_MEMORY_LIMIT:-1536m}
    cpus: ${REDIS_CPUS:-1}
    healthcheck:
      # PONG only when authenticated and loaded (a NOAUTH or LOADING error reply is not healthy)
      test: ["CMD-SHELL", "redis-cli ping | grep -q PONG"]
      interval: 5s
      timeout: 3s
      retries: 12
      start_period: 10s
    restart: unless-stopped

  # the wells' models (MODEL_STORE=s3), shared by every API process and worker; the API creates
  # the bucket S3_BUCKET at its start where it is missing. Its credentials are the services' AWS ones.
  minio:
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    command: ["server", "/data"]
    environment:
      MINIO_ROOT_USER: ${AWS_ACCESS_KEY_ID:?set AWS_ACCESS_KEY_ID in .env (MinIO's user, e.g. rodpump)}
      MINIO_ROOT_PASSWORD: ${AWS_SECRET_ACCESS_KEY:?set AWS_SECRET_ACCESS_KEY in .env (openssl rand -hex 32)}
    volumes:
      - minio-data:/data
    mem_limit: ${MINIO_MEMORY_LIMIT:-1g}
    cpus: ${MINIO_CPUS:-1}
    healthcheck:
      # the image's own client: ready once the server takes requests
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 3s
      retries: 12
      start_period: 10s
    restart: unless-stopped

  api:
    build: .
    image: rodpump:latest
    # uvicorn with the settings' bounds on slow and oversized clients (MAX_HEADER_BYTES, BODY_TIMEOUT_S, ...)
    command: ["rodpump", "api", "--host", "0.0.0.0", "--port", "8000", "--workers", "${API_PROCESSES:-2}"]
    env_file: .env
    environment:
      REDIS_URL: redis://:${REDIS_PASSWORD}@redis:6379/0
      MODEL_STORE: s3
      S3_ENDPOINT_URL: http://minio:9000
    # no fixed host port, so the service scales: each container gets an ephemeral host port
    # (`docker compose port api 8000`); put a load balancer in front, or pin one with an override file
    ports:
      - "8000"
    # each API process grows to about 300 MB + 1 MB per loaded model session (MODEL_SESSIONS, 512)
    mem_limit: ${API_MEMORY_LIMIT:-3g}
    cpus: ${API_CPUS:-2}
    depends_on:
      redis:
        condition: service_healthy
      minio:
        condition: service_healthy
    healthcheck:
      # slim images have no curl; /readyz answers 200 only when Redis answers and the model store is writable
      test: ["CMD", "python", "-c",
             "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2).status != 200)"]
      interval: 10s
      timeout: 3s
      retries: 6
      start_period: 20s
    restart: unless-stopped

  worker:
    image: rodpump:latest
    command: ["rodpump", "worker", "--queues", "train,invert,simulate"]
    env_file: .env
    environment:
      REDIS_URL: redis://:${REDIS_PASSWORD}@redis:6379/0
      MODEL_STORE: s3
      S3_ENDPOINT_URL: http://minio:9000
    mem_limit: ${WORKER_MEMORY_LIMIT:-2g}
    cpus: ${WORKER_CPUS:-1}
    depends_on:
      redis:
        condition: service_healthy
      minio:
        condition: service_healthy
      # the api service builds the image this one runs (and, at its start, the bucket)
      api:
        condition: service_healthy
    # SIGTERM asks RQ for a warm shutdown: the running job finishes first.
    stop_signal: SIGTERM
    stop_grace_period: 5m
    restart: unless-stopped

volumes:
  redis-data:
  minio-data:
