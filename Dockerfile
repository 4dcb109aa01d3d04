# sealdem: multi-stage build.
#   web     builds the dashboard (scripts/web-build: web/src + uPlot from npm → web/dist);
#   build   compiles the release binary, which embeds web/dist;
#   runtime a small Debian image with a non-root user and a volume for the data directory.
# Linted by scripts/lint-dockerfile (hadolint, failing on warnings).

FROM node:22-bookworm-slim AS web
WORKDIR /src
COPY scripts/web-build scripts/web-build
COPY web/package.json web/package-lock.json web/
RUN mkdir -p server/src/serve
COPY web/src web/src
# web-build touches server/src/serve/web.rs when the set of files changes; only web/dist
# leaves this stage.
RUN scripts/web-build

FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
COPY --from=web /src/web/dist web/dist
RUN cargo build --release --locked -p sealdem

FROM debian:bookworm-slim AS runtime
RUN groupadd --gid 10001 sealdem && useradd --create-home --uid 10001 --gid 10001 sealdem
COPY --from=build /src/target/release/sealdem /usr/local/bin/sealdem
COPY --from=build /src/examples /opt/sealdem/examples
USER 10001:10001
WORKDIR /home/sealdem
VOLUME ["/home/sealdem/sealdem-data"]
# 8080: the HTTP API and dashboard; 9876: the Rerun gRPC endpoint the jobs stream to
# (viewer URL rerun+http://HOST:9876/proxy).
EXPOSE 8080 9876
# No curl in the slim image: bash's /dev/tcp sends one HTTP/1.0 request and the check
# passes when the answer is 200 with status ok. A `sealdem worker` container has no HTTP
# port: it is healthy while it runs.
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
    CMD ["bash", "-c", "[[ $(tr '\\0' ' ' </proc/1/cmdline) == *' worker '* ]] && exit 0; exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /api/health HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && r=$(cat <&3) && [[ $r == 'HTTP/1.'[01]' 200'* && $r == *'\"status\":\"ok\"'* ]]"]
ENTRYPOINT ["/usr/local/bin/sealdem"]
# Inside the container the service must listen on every interface for the published ports;
# the addresses are given explicitly, as everywhere (the Rerun endpoint takes the IP of
# --listen).
# The same image is a worker for a server with --database postgres://…: run it with the
# command `worker --database postgres://… --server http://SERVER:8080` (see the README).
CMD ["serve", "--listen", "0.0.0.0:8080", "--data", "/home/sealdem/sealdem-data", "--rerun-grpc-port", "9876"]
