# okrobot configuration. Every key is listed with its default; an unknown key or an out-of-range
# value stops the server at start-up with a message naming the key. Override any key on the
# command line with `--set key=value` (the value is YAML: --set auth.tokens=[abc]).

server:
  # HOST:PORT to bind. Port 0 picks a free port (the real one is printed and written to
  # <data>/server.json). A non-loopback address requires auth.tokens (or auth.allow_open).
  listen: 127.0.0.1:8080
  # Open connections (HTTP and WebSocket) beyond this are answered 503 and closed. 1..100000
  max_connections: 256
  # Largest JSON request body, bytes. Uploads have their own limit (uploads.max_bytes). 1024..1e9
  max_body_bytes: 1048576
  # Seconds a client may take to send a request header (slowloris guard). 0.1..3600
  header_timeout_s: 10
  # Seconds a kept-alive connection may sit idle between requests. 0.1..86400
  idle_timeout_s: 60
  # Seconds allowed between body bytes of a request (uploads). 0.1..86400
  body_timeout_s: 300
  # Threads serving sockets (engine work and file I/O never run on them). 0 = one per core. 0..64
  io_threads: 0
  # Folder served at "/". Empty: web/dist (the built web app) or web/ of the source tree.
  web_root: ""
  # Enables /api/v1/debug/* (event publishing for tests). Never on in production.
  debug_routes: false

auth:
  # Accepted bearer tokens (Authorization: Bearer <token>); empty list = no auth.
  tokens: []
  # With tokens set: false lets clients on the loopback interface in without a token.
  required_for_loopback: true
  # Allow binding a non-loopback address without any token (an open robot: think twice).
  allow_open: false

store:
  # SQLite database file. Empty: <data>/okrobot.db
  path: ""
  # normal: every acknowledged write survives a crash of the process (kill -9);
  # full: also survives power loss (an fsync per commit; slower). normal|full
  synchronous: normal

engine:
  # Engine worker threads (perception, mapping, planning). 0 = one per CPU core. 0..256
  threads: 0
  # Engine tasks that may wait for a worker; when full, new work is refused with 503
  # (problem+json code `overloaded`, Retry-After) instead of queuing without bound. 1..1000000
  queue_limit: 256

log:
  # trace|debug|info|warn|error|off  (debug logs one line per request)
  level: info
  # text|json (json: one object per line, for log shippers)
  format: text

robot:
  # none: no robot; dds: Cyclone DDS speaking stretch_driver's ROS 2 interface (or `okrobot sim`)
  link: none
  # DDS domain id (ROS_DOMAIN_ID of the robot). 0..232
  dds_domain: 0
  # Seconds without joint_states before the link counts as lost. 0.05..60
  link_timeout_s: 1.0

perception:
  # labels: synthetic homes only (ground-truth masks from `okrobot synth` scans, a lexical text
  #   encoder, realism knobs below); torch: TorchScript OWL-ViT exported by scripts/export_models.py
  #   into model_dir; none: geometry only (obstacle grid, no semantic queries). labels|torch|none
  backend: labels
  # torch: folder with the exported models, tokenizer files and preprocess.json
  model_dir: ""
  # torch: cpu|cuda (cuda needs a LibTorch built with CUDA)
  device: cpu
  # torch: detections scoring below this are dropped (OK-Robot uses 0.15). 0..1
  score_threshold: 0.15
  # labels: probability an instance is left out of a frame. 0..1
  miss_rate: 0.15
  # labels: probability a label is swapped for a sibling of its category (mug/cup). 0..1
  confusion_rate: 0.05
  # labels: masks are eroded or dilated by 0..this many pixels. 0..8
  mask_jitter_px: 2
  # labels: scores are drawn from [1 - score_jitter, 1]. 0..0.9
  score_jitter: 0.1

planning:
  # Arm motion planner (OMPL, joint space: lift, arm, wrist yaw/pitch/roll) for grasp and drop
  # motions. An unknown name fails start-up listing the valid ones. rrtconnect|prm
  arm: rrtconnect
  # OMPL solve time per arm plan, seconds. 0.01..60
  arm_time_budget_s: 1.0
  # Plan previews (POST /api/v1/maps/{id}/plan) kept in memory per server, newest first, so that
  # occupancy.png?overlay=plan:<plan_id> can draw them; older ones are forgotten. 1..10000
  previews_kept: 64

uploads:
  # Largest accepted scan upload, bytes (default 8 GiB). Refused with 413 before any byte is stored.
  max_bytes: 8589934592
  # Unfinished uploads untouched for this many hours are deleted.
  expire_hours: 24

events:
  # Events kept in memory per topic for WebSocket resume (older ones come from the store). 16..1e6
  ring_size: 1024
  # Messages queued for one WebSocket client before it is dropped with close code 1008. 1..100000
  client_queue: 256

jobs:
  # Pick-and-drop jobs (POST /api/v1/jobs). The task's limits (engine/task TaskOptions):
  # a job is refused (409 low_battery) when the battery is below this fraction; unknown passes. 0..1
  min_battery_fraction: 0.15
  # Objects tried when the first is not where the map says. 1..20
  max_candidates: 3
  # Grasps tried per object. 1..20
  max_grasp_attempts: 3
  # Base placements tried per target. 1..20
  max_base_poses: 3
  # Base re-plans per navigation leg. 0..20
  max_replans: 3
  # Robot-clock seconds allowed per navigation leg / perception / grasp / drop / localisation. 1..3600
  navigate_timeout_s: 180
  perceive_timeout_s: 30
  grasp_timeout_s: 120
  drop_timeout_s: 90
  localize_timeout_s: 30
  # Localisation (ICP of head-camera depth against the map) fails above this mean distance, m. 0.001..1
  icp_max_fitness_m: 0.06
  # Run ICP at the start and after each navigation leg.
  refine_localization: true
  # Head-camera frames update the live grid and voxels while a job runs.
  update_map: true
  # The job runner (server/job_runner.h): one job at a time on its own thread, the rest wait
  # FIFO; beyond this many waiting jobs POST /api/v1/jobs answers 503 overloaded. 1..10000
  queue_limit: 100
  # Hub progress events per job at most this often, seconds (phase changes always go out). 0.05..60
  progress_event_interval_s: 0.25
  # Hours an Idempotency-Key replays its first answer (Stripe: 24). 0.001..8760
  idempotency_ttl_h: 24
  # GET /api/v1/status reports "error" for this many minutes after a job failed. 0..1440
  status_error_minutes: 10
  # The Stretch model (URDF) jobs plan with. Empty: config/stretch.urdf of the source tree.
  urdf_path: ""
  # Webhook deliveries: tries per event (waits of webhook_backoff_s, doubling: 1, 2, 4, 8 s). 1..10
  webhook_max_attempts: 5
  # Seconds before the second try. 0.01..3600
  webhook_backoff_s: 1
  # Seconds one try may take (connect, send, answer). 0.1..60
  webhook_timeout_s: 5

# Webhooks: every job state change whose state is listed in `events` ("*" = all) is POSTed as
# {"type": "job.<state>", "job": {...}, "time": <unix s>} to `url`, with the header
# Okrobot-Signature: t=<unix s>,v1=<hex HMAC-SHA256 of "<t>.<body>" keyed by `secret`> (verify it
# as the README's Jobs section shows). http:// only (https is refused at start-up: no TLS client
# yet). A secret has at least 8 characters. Example:
#   webhooks:
#     - url: http://homeassistant.local:8123/api/webhook/okrobot-jobs
#       secret: change-me-please
#       events: [succeeded, failed, canceled]
webhooks: []
