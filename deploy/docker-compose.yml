# paper-experiment-circle with every process its own container, on one private network.
#   deploy/up.sh            (sets DGVF_EPOCH a little in the future, then `docker compose up`)
# The monitor writes its summary and recording into ./out (a bind mount).
x-dgvf: &dgvf
  image: ${DGVF_IMAGE:-dgvf}
  depends_on: [router]
  networks: [swarm]
x-agent: &agent
  <<: *dgvf

services:
  router:
    image: ${DGVF_IMAGE:-dgvf}
    command: ["router", "--listen", "tcp/0.0.0.0:7447"]
    networks: [swarm]
  target:
    <<: *dgvf
    command: ["target", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447",
              "--epoch", "${DGVF_EPOCH:?set DGVF_EPOCH (deploy/up.sh does)}"]
  monitor:
    <<: *dgvf
    command: ["monitor", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447",
              "--epoch", "${DGVF_EPOCH:?}", "--no-status", "--until", "60",
              "--record", "/out/recording.rrd", "--summary", "/out/summary.json"]
    volumes: ["./out:/out"]
  agent-0: {<<: *agent, command: ["agent", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447", "--epoch", "${DGVF_EPOCH:?}", "--id", "0"]}
  agent-1: {<<: *agent, command: ["agent", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447", "--epoch", "${DGVF_EPOCH:?}", "--id", "1"]}
  agent-2: {<<: *agent, command: ["agent", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447", "--epoch", "${DGVF_EPOCH:?}", "--id", "2"]}
  agent-3: {<<: *agent, command: ["agent", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447", "--epoch", "${DGVF_EPOCH:?}", "--id", "3"]}
  agent-4: {<<: *agent, command: ["agent", "--scenario", "paper-experiment-circle", "--connect", "tcp/router:7447", "--epoch", "${DGVF_EPOCH:?}", "--id", "4"]}

networks:
  swarm: {}
