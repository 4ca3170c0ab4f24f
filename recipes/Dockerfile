# The kitchen-sim binary and the regression scenarios, for the Kubernetes and Slurm recipes in this folder.
# Build from the repository root:  docker build -f recipes/Dockerfile -t kitchen-sim .
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked && cp target/release/kitchen-sim /usr/local/bin/kitchen-sim

FROM debian:bookworm-slim
COPY --from=build /usr/local/bin/kitchen-sim /usr/local/bin/kitchen-sim
# The scenarios name their scenes relative to themselves: keep the repository layout.
COPY --from=build /src/scenes /work/scenes
COPY --from=build /src/assets /work/assets
COPY --from=build /src/tests/scenarios /work/tests/scenarios
COPY --from=build /src/tests/tasks /work/tests/tasks
WORKDIR /work
ENTRYPOINT ["kitchen-sim"]
CMD ["regress", "tests/scenarios"]
