openapi: 3.0.3
info:
  title: okrobot
  version: 0.1.0
  description: |
    Open-vocabulary pick-and-drop for the Hello Robot Stretch. Every error is
    `application/problem+json` (RFC 9457) with `type`, `title`, `status`, `detail`, `code`
    and, where one field is at fault, `field`. Every response carries `X-Request-Id`
    (echoed from the request when given). WebSocket events: see api/events.md.
servers:
  - url: http://localhost:8080
security:
  - bearer: []
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: Required under /api/v1 when `auth.tokens` is configured.
  parameters:
    Id:
      name: id
      in: path
      required: true
      schema: {type: string}
    TusResumable:
      name: Tus-Resumable
      in: header
      required: true
      schema: {type: string, enum: ["1.0.0"]}
  responses:
    Problem:
      description: An error.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
  schemas:
    Pose2D:
      type: object
      properties: {x: {type: number}, y: {type: number}, yaw: {type: number, description: radians, counter-clockwise from +x}}
    PlanLeg:
      type: object
      properties:
        text: {type: string}
        ok: {type: boolean}
        reason: {type: string, description: "ok | not_found | ambiguous | start_outside_grid | start_blocked | goal_blocked | goal_unreachable | no_free_cell_near_target | target_out_of_reach | canceled | timed_out"}
        query:
          type: object
          description: "the query answer: {status, reason, parsed, best_similarity, threshold, candidates (as POST .../query, thumbnail null), anchor?}"
        target:
          description: "map frame [x, y, z] (metres): pick = the candidate's centre, place = the drop point; null when the query did not resolve"
          type: array
          nullable: true
          items: {type: number}
        base_goal:
          type: object
          nullable: true
          description: "null when no placement candidate was scored"
          properties:
            ok: {type: boolean}
            reason: {type: string}
            pose: {$ref: "#/components/schemas/Pose2D"}
            cell: {type: array, items: {type: integer}, description: "[i, j] of the grid"}
            score: {type: object, properties: {distance_m: {type: number}, standoff: {type: number}, clearance: {type: number}, total: {type: number}}}
            candidates: {type: integer, description: free reachable cells within 1 m of the target}
            ik:
              type: object
              description: "the IK at the goal (or the best candidate's report when none reaches)"
              properties:
                status: {type: string, description: "ok | too_high | too_low | too_far | too_close | orientation_unreachable | no_solution"}
                message: {type: string}
                tried: {type: integer}
                base_translation_m: {type: number}
                base_rotation_rad: {type: number}
                joints: {type: object, additionalProperties: {type: number}}
                position_error_m: {type: number}
            reach:
              type: object
              nullable: true
              description: "from a found base goal: map voxels on the arm's straight line to the target (at its centre height or just over its top, the better) and on the head camera's line of sight; behind_obstacle when either crosses one (a shelf's side panel, a cupboard's front: IK alone does not see it)"
              properties:
                arm_blocked: {type: integer}
                camera_blocked: {type: integer}
                behind_obstacle: {type: boolean}
        path:
          type: object
          nullable: true
          description: "null when there is no base goal"
          properties:
            ok: {type: boolean}
            reason: {type: string}
            waypoints: {type: array, items: {$ref: "#/components/schemas/Pose2D"}}
            length_m: {type: number}
            cost: {type: number}
            expanded: {type: integer}
    PlanPreview:
      type: object
      properties:
        plan_id: {type: string}
        map_id: {type: string}
        frame: {type: string, enum: [map]}
        ok: {type: boolean, description: both legs ok}
        start: {$ref: "#/components/schemas/Pose2D"}
        pick: {$ref: "#/components/schemas/PlanLeg"}
        place: {$ref: "#/components/schemas/PlanLeg"}
        overlay: {type: string, description: "the occupancy.png URL that draws this plan"}
    Problem:
      type: object
      required: [type, title, status, detail, code]
      properties:
        type: {type: string, example: "https://okrobot.dev/problems/not_found"}
        title: {type: string}
        status: {type: integer}
        detail: {type: string}
        code:
          type: string
          enum: [invalid_argument, invalid_config, not_found, conflict, payload_too_large, unsupported_media,
                 unauthorized, method_not_allowed, corrupt_input, precondition_failed, unavailable,
                 robot_link_lost, timeout, canceled, not_implemented, io_error, internal, overloaded,
                 perception_unavailable, encoder_mismatch]
        field: {type: string, description: The request field, header or parameter at fault.}
        instance: {type: string}
        request_id: {type: string}
    Scan:
      type: object
      properties:
        id: {type: string}
        name: {type: string}
        state: {type: string, enum: [indexing, ready, invalid]}
        error: {type: string, description: Why the scan is invalid (empty otherwise).}
        size_bytes: {type: integer}
        frames: {type: integer}
        fps: {type: number}
        duration_s: {type: number}
        rgb_size: {type: array, items: {type: integer}, description: "[width, height]"}
        depth_size: {type: array, items: {type: integer}}
        camera_type: {type: string, enum: [lidar, faceid]}
        has_confidence: {type: boolean}
        depth_m: {type: object, properties: {min: {type: number}, median: {type: number}, max: {type: number}}}
        confidence_histogram: {type: array, items: {type: integer}, description: "[low, medium, high]"}
        trajectory_m: {type: number}
        format: {type: string, enum: [r3d, exr_jpg]}
        ground_truth: {type: boolean, description: The file carries okrobot synthetic ground truth.}
        created: {type: number}
        updated: {type: number}
        links: {type: object}
    Upload:
      type: object
      properties:
        id: {type: string}
        length: {type: integer}
        offset: {type: integer}
        filename: {type: string}
        complete: {type: boolean}
        scan_id: {type: string, nullable: true}
        created: {type: number}
        updated: {type: number}
    Job:
      type: object
      description: |
        A pick-and-drop job. `state`: queued -> executing -> succeeded | failed, or -> canceling
        -> canceled (a queued job goes straight to canceled). `error_code` (failed/canceled):
        object_not_found, ambiguous_query, no_path, unreachable, grasp_failed, object_dropped,
        drop_failed, localization_failed, robot_link_lost, runstopped, not_homed, low_battery,
        not_aligned, timeout, canceled, interrupted (the server stopped while it ran), or an
        engine code (not_implemented, conflict, ...) when the job could not start.
      properties:
        id: {type: string}
        map_id: {type: string}
        pick: {type: string}
        place: {type: string}
        confirm: {nullable: true, allOf: [{$ref: "#/components/schemas/ConfirmedTarget"}]}
        confirm_place: {nullable: true, allOf: [{$ref: "#/components/schemas/ConfirmedTarget"}]}
        state: {type: string, enum: [queued, executing, canceling, succeeded, failed, canceled]}
        phase: {type: string, description: "localizing, navigating_to_object, perceiving_object, grasping, lifting, navigating_to_receptacle, perceiving_receptacle, dropping, done ('' while queued)"}
        progress: {type: number, minimum: 0, maximum: 1}
        attempts: {type: integer, description: recoveries used (retries of grasps, base poses, candidates)}
        error_code: {type: string}
        error_msg: {type: string}
        created: {type: number}
        updated: {type: number}
        started: {type: number, nullable: true}
        finished: {type: number, nullable: true}
        timings: {type: array, items: {type: object, properties: {phase: {type: string}, seconds: {type: number}}}}
        plan: {$ref: "#/components/schemas/JobPlan"}
        links: {type: object}
        events: {type: array, description: "GET /jobs/{id} only: the job's history, oldest first", items: {type: object, properties: {seq: {type: integer}, time: {type: number}, data: {$ref: "#/components/schemas/JobEvent"}}}}
        webhooks: {type: array, description: "GET /jobs/{id} only: webhook deliveries", items: {$ref: "#/components/schemas/WebhookDelivery"}}
    ConfirmedTarget:
      type: object
      description: |
        A candidate the user chose from a /query answer (its `center`, and `extent` or `min` and
        `max`; the other candidate fields are accepted and ignored). Map frame, metres.
      required: [center]
      properties:
        center: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
        extent: {type: array, items: {type: number, minimum: 0}, minItems: 3, maxItems: 3}
    JobPlan:
      type: object
      description: What the task planned and did, map frame (`{}` until the job ends).
      properties:
        frame: {type: string, enum: [map]}
        pick_target: {type: array, items: {type: number}, nullable: true}
        place_target: {type: array, items: {type: number}, nullable: true}
        base_goals: {type: array, items: {$ref: "#/components/schemas/Pose2D"}}
        path: {type: array, items: {$ref: "#/components/schemas/Pose2D"}}
        grasp: {type: object, nullable: true, properties: {center: {type: array, items: {type: number}}, approach: {type: array, items: {type: number}}, width: {type: number}, score: {type: number}, source: {type: string}}}
        drop_point: {type: array, items: {type: number}, nullable: true}
        localizations: {type: array, items: {type: object, properties: {dx: {type: number}, dy: {type: number}, dyaw: {type: number}, fitness_m: {type: number}, accepted: {type: boolean}, pose: {$ref: "#/components/schemas/Pose2D"}}}}
        candidates: {type: array, items: {type: array, items: {type: number}}}
    Pose2D:
      type: object
      properties: {x: {type: number}, y: {type: number}, yaw: {type: number, description: radians}}
    JobEvent:
      type: object
      description: "An event of the `jobs` and `jobs/<id>` topics (see api/events.md)"
      properties:
        event: {type: string, enum: [state, phase, progress]}
        job_id: {type: string}
        state: {type: string}
        phase: {type: string}
        progress: {type: number}
        attempt: {type: integer}
        distance_remaining: {type: number, description: metres left on a navigation leg}
        pose_map: {$ref: "#/components/schemas/Pose2D"}
        message: {type: string}
        error_code: {type: string}
        error_msg: {type: string}
    WebhookDelivery:
      type: object
      properties:
        id: {type: string}
        url: {type: string}
        event: {type: string, example: job.succeeded}
        attempts: {type: integer}
        status_code: {type: integer, nullable: true}
        last_error: {type: string}
        delivered: {type: boolean}
        done: {type: boolean, description: no more tries (delivered, or all jobs.webhook_max_attempts used)}
        next_attempt_at: {type: number, nullable: true}
        created: {type: number}
        updated: {type: number}
    Alignment:
      type: object
      properties:
        map_id: {type: string}
        pose: {$ref: "#/components/schemas/Pose2D"}
        odom_pose: {$ref: "#/components/schemas/Pose2D"}
        map_from_odom: {$ref: "#/components/schemas/Pose2D"}
        method: {type: string, enum: [two_points, pose]}
        input: {type: object}
        created: {type: number}
    Status:
      type: object
      description: Flat, for Home Assistant's RESTful sensor (value_template "{{ value_json.state }}").
      properties:
        state: {type: string, enum: [idle, busy, error, offline], description: "offline: robot link down; error: run-stopped, or the last job failed within jobs.status_error_minutes; busy: a job runs"}
        reason: {type: string}
        job: {type: object, nullable: true, properties: {id: {type: string}, state: {type: string}, phase: {type: string}, progress: {type: number}, pick: {type: string}, place: {type: string}}}
        queued: {type: integer}
        last_job: {type: object, nullable: true}
        robot: {type: object, properties: {connected: {type: boolean}, battery: {type: number, nullable: true}, runstopped: {type: boolean}, homed: {type: boolean}}}
    MapOptions:
      type: object
      additionalProperties: false
      description: |
        Every key is optional (defaults shown). An unknown key or an out-of-range value is a 400
        whose `field` is `options.<key>`. GET returns every option as used.
      properties:
        stride: {type: integer, minimum: 1, maximum: 1000, default: 1, description: use every stride-th frame}
        max_frames: {type: integer, minimum: 0, default: 0, description: "at most this many frames, evenly spread (0 = all)"}
        max_speed_mps: {type: number, default: 1.5, description: skip frames whose camera moves faster (motion blur)}
        max_turn_dps: {type: number, default: 120, description: "... or turns faster, degrees/s"}
        refine_poses: {type: boolean, default: true, description: "register keyframes against the map so far, taking out the scan's pose drift where it sees surfaces again"}
        refine_interval_s: {type: number, minimum: 0.05, maximum: 10, default: 0.33, description: scan time between keyframes of the pose refinement}
        confidence: {type: string, enum: [high, medium, low], default: high, description: "depth pixels kept by confidence (scans without confidence use a depth-edge filter)"}
        grid_confidence: {type: string, enum: [high, medium, low], default: medium, description: the confidence the obstacle grid accepts}
        min_depth: {type: number, default: 0.1}
        max_depth: {type: number, default: 3.0}
        edge_threshold: {type: number, default: 0.05}
        voxel_size: {type: number, minimum: 0.01, maximum: 0.5, default: 0.05}
        float16: {type: boolean, default: true, description: store embeddings as half floats}
        cell_size: {type: number, minimum: 0.02, maximum: 1, default: 0.1, description: obstacle grid cell, metres}
        obstacle_min_z: {type: number, default: 0.1, description: obstacle band over the floor, metres}
        obstacle_max_z: {type: number, default: 1.5}
        inflation_radius: {type: number, minimum: 0, maximum: 2, default: 0.2}
        min_obstacle_points: {type: integer, minimum: 0, default: 0, description: "points for an obstacle cell at the reference density (0 = automatic)"}
        floor_plane: {type: array, items: {type: number}, minItems: 4, maxItems: 4, description: "override the floor fit: n.x, n.y, n.z, d in the scan's frame (n.p + d = 0, n up)"}
        align_walls: {type: boolean, default: true, description: turn the map about z so the dominant walls run along x and y}
        labels: {type: array, items: {type: string}, description: "detector prompts (empty = the backend's default list)"}
        seed: {type: integer, default: 1, description: labels backend realism seed}
    MapBuild:
      type: object
      description: Progress of a running build (only while `building`).
      properties:
        phase: {type: string, description: "queued, opening, floor, frames, grid, done, writing"}
        progress: {type: number, minimum: 0, maximum: 1}
        frames_done: {type: integer}
        frames_total: {type: integer}
        elapsed_s: {type: number}
        eta_s: {type: number, nullable: true, description: estimated seconds left (null until known)}
    Map:
      type: object
      properties:
        id: {type: string}
        scan_id: {type: string}
        state: {type: string, enum: [building, ready, failed, canceled, invalid]}
        progress: {type: number}
        error: {type: string, description: "Why the map failed, was canceled or is invalid (empty otherwise)"}
        error_code: {type: string, description: "The error code of `error` (e.g. perception_unavailable, canceled, corrupt_input); empty otherwise"}
        options: {$ref: "#/components/schemas/MapOptions"}
        backend:
          type: object
          properties:
            name: {type: string, enum: [labels, torch, none]}
            model_id: {type: string}
            embedding_dim: {type: integer}
            semantic: {type: boolean}
        build: {$ref: "#/components/schemas/MapBuild"}
        result:
          type: object
          description: |
            The map's summary (ready and invalid maps): voxels, memory, bounds, floor fit,
            `T_scan_map` (the map frame in the scan's own frame: p_scan = T_scan_map * p_map, 4x4
            row-major), grid size, per-phase timings, frames used, `pose_refinement` (enabled,
            keyframes, accepted, max_correction_m, max_correction_deg, time_s).
          additionalProperties: true
        created: {type: number}
        updated: {type: number}
        links: {type: object}
    MapGrid:
      type: object
      description: |
        The obstacle grid in the map frame (z up, floor z = 0). `cells` and `inflated` are
        base64 of width * height bytes, row-major, index j * width + i, row j along +y (north);
        cell (i, j) covers origin + resolution * [i, i+1) x [j, j+1). Bytes: 0 free, 1 obstacle,
        2 unexplored. `inflated`: obstacles grown by `inflation_radius` (what planners use).
      properties:
        map_id: {type: string}
        frame: {type: string, enum: [map]}
        resolution: {type: number, description: metres per cell}
        origin: {type: array, items: {type: number}, description: "[x, y] of the corner of cell (0, 0), metres"}
        width: {type: integer}
        height: {type: integer}
        encoding: {type: string, enum: [base64]}
        states: {type: object, description: "{\"free\":0,\"obstacle\":1,\"unexplored\":2}"}
        layout: {type: string}
        cells: {type: string, format: byte}
        inflated: {type: string, format: byte}
        inflation_radius: {type: number}
        largest_free_region_cells: {type: integer}
    MapPoints:
      type: string
      format: binary
      description: |
        Little-endian. A 32-byte header, then the positions, then the colours (planar, so a
        browser can wrap them as Float32Array / Uint8Array without copying):

        | offset | type | field |
        |---|---|---|
        | 0 | char[4] | magic `OKPT` |
        | 4 | uint32 | version (1) |
        | 8 | uint32 | N, points in this body |
        | 12 | uint32 | voxels in the map (N is fewer after `max_points`) |
        | 16 | float32 | voxel size, metres |
        | 20 | uint32 | byte offset of the positions (32) |
        | 24 | uint32 | byte offset of the colours (32 + 12 N) |
        | 28 | uint32 | flags (0) |
        | 32 | float32[3 N] | x, y, z per point: the voxel's mean position, map frame, metres |
        | 32 + 12 N | uint8[3 N] | r, g, b per point (sRGB) |

        Body size = 32 + 15 N. Downsampling keeps every (total / N)-th voxel of the map's
        (z, y, x)-sorted order: deterministic and spread over the whole map.
    RobotState:
      type: object
      properties:
        connected: {type: boolean}
        mode: {type: string}
        runstopped: {type: boolean}
        homed: {type: boolean}
        battery: {type: object}
        pose: {type: object}
        joints: {type: object}
        alignment: {nullable: true, description: "the alignment given last (POST /robot/alignment), any map", allOf: [{$ref: "#/components/schemas/Alignment"}]}
paths:
  /healthz:
    get:
      summary: Liveness
      security: []
      responses:
        "200": {description: "{\"status\":\"ok\"}"}
  /readyz:
    get:
      summary: Readiness (store open, engine running)
      security: []
      responses:
        "200": {description: Ready}
        "503": {description: "Not ready; `reasons` lists why"}
  /metrics:
    get:
      summary: Prometheus metrics (text format 0.0.4)
      security: []
      responses:
        "200": {description: Metrics text}
  /api/v1:
    get:
      summary: API index (every route)
      responses:
        "200": {description: Routes}
        "401": {$ref: "#/components/responses/Problem"}
  /api/v1/events:
    get:
      summary: WebSocket event stream (see api/events.md)
      description: |
        Upgrade to WebSocket. Auth (when tokens are configured) by any one of:
        `Authorization: Bearer <token>` (scripts); the subprotocols
        `Sec-WebSocket-Protocol: okrobot.v1, bearer.<token>` (browsers; the token must be made of
        RFC 7230 token characters); or `okrobot.v1, ticket.<ticket>` with a single-use ticket from
        `POST /api/v1/events/ticket`. The server answers `Sec-WebSocket-Protocol: okrobot.v1` when the
        client offered it and never echoes a credential. `?access_token=` is no longer accepted
        (401; it is redacted from logs): tokens in URLs end up in logs and history.
        Client -> server: `{"op":"subscribe","topics":[...],"since":N|{topic:N}}`,
        `{"op":"unsubscribe","topics":[...]}`, `{"op":"ping"}`.
        Server -> client: `hello`, `subscribed` (current seq per topic), `event`
        (`topic`, `seq`, `time`, `data`), `error`, `pong`. A client whose queue exceeds
        `events.client_queue` is closed with code 1008. At most 64 subscriptions per connection;
        messages of at most 64 KiB, nested at most 8 deep. A plain GET (no Upgrade) gets 400.
      parameters:
        - {name: Sec-WebSocket-Protocol, in: header, schema: {type: string},
           description: "`okrobot.v1, bearer.<token>` or `okrobot.v1, ticket.<ticket>`"}
      responses:
        "101": {description: "Switching protocols (`Sec-WebSocket-Protocol: okrobot.v1` when offered)"}
        "400": {$ref: "#/components/responses/Problem"}
        "401": {$ref: "#/components/responses/Problem"}
  /api/v1/events/ticket:
    post:
      summary: A single-use ticket that opens one WebSocket on /api/v1/events within 30 s
      description: |
        For browsers, which cannot set `Authorization` on a WebSocket upgrade. Offer
        `subprotocols` from the answer as they are (`new WebSocket(url, body.subprotocols)`).
        A ticket is used up by the upgrade that presents it, whether or not the upgrade then
        succeeds; an expired or unknown ticket gets 401.
      responses:
        "201":
          description: "The ticket (`Cache-Control: no-store`)"
          content:
            application/json:
              schema:
                type: object
                properties:
                  ticket: {type: string, description: 32 hex digits}
                  expires_in_s: {type: number, example: 30}
                  subprotocols: {type: array, items: {type: string}, example: ["okrobot.v1", "ticket.0123..."]}
        "401": {$ref: "#/components/responses/Problem"}
  /api/v1/uploads:
    options:
      summary: tus capabilities
      responses:
        "204": {description: "Tus-Version, Tus-Extension (creation,termination), Tus-Max-Size"}
    post:
      summary: Create a tus upload
      parameters:
        - $ref: "#/components/parameters/TusResumable"
        - {name: Upload-Length, in: header, required: true, schema: {type: integer}}
        - {name: Upload-Metadata, in: header, schema: {type: string}, description: "e.g. `filename aG9tZS5yM2Q=`"}
      responses:
        "201": {description: "Created; `Location` names the upload"}
        "400": {$ref: "#/components/responses/Problem"}
        "412": {$ref: "#/components/responses/Problem"}
        "413": {$ref: "#/components/responses/Problem"}
  /api/v1/uploads/{id}:
    parameters: [{$ref: "#/components/parameters/Id"}]
    head:
      summary: Current offset of an upload
      responses:
        "200": {description: "Upload-Offset, Upload-Length"}
        "404": {$ref: "#/components/responses/Problem"}
    get:
      summary: Upload as JSON (shows `scan_id` once complete)
      responses:
        "200":
          description: The upload
          content: {application/json: {schema: {$ref: "#/components/schemas/Upload"}}}
        "404": {$ref: "#/components/responses/Problem"}
    patch:
      summary: Append bytes at Upload-Offset (streamed to disk)
      description: |
        One PATCH per upload at a time. A PATCH that arrives while another is writing ends the other
        one and answers 409 (so does the ended one): HEAD for the offset and retry, as tus clients do
        on 409 (this is also how a client resumes before the server noticed its old connection died).
        A DELETE during a PATCH ends the PATCH with 409; it registers nothing.
      parameters:
        - $ref: "#/components/parameters/TusResumable"
        - {name: Upload-Offset, in: header, required: true, schema: {type: integer}}
      requestBody:
        content:
          application/offset+octet-stream: {schema: {type: string, format: binary}}
      responses:
        "204": {description: "New `Upload-Offset`; `X-Scan-Id` when the upload completed"}
        "409": {$ref: "#/components/responses/Problem"}
        "412": {$ref: "#/components/responses/Problem"}
        "413": {$ref: "#/components/responses/Problem"}
        "415": {$ref: "#/components/responses/Problem"}
    delete:
      summary: Terminate an upload (its bytes are deleted)
      parameters: [{$ref: "#/components/parameters/TusResumable"}]
      responses:
        "204": {description: Deleted}
        "404": {$ref: "#/components/responses/Problem"}
  /api/v1/scans:
    get:
      summary: List scans, newest first
      responses:
        "200":
          description: "{\"scans\":[Scan]}"
    post:
      summary: Upload a scan file as the request body (curl --data-binary @home.r3d)
      parameters:
        - {name: name, in: query, schema: {type: string}, description: "Display name (or header X-Filename)"}
      requestBody:
        content:
          application/octet-stream: {schema: {type: string, format: binary}}
      responses:
        "201":
          description: Registered, state `indexing`
          content: {application/json: {schema: {$ref: "#/components/schemas/Scan"}}}
        "400": {$ref: "#/components/responses/Problem"}
        "413": {$ref: "#/components/responses/Problem"}
  /api/v1/scans/{id}:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: One scan
      responses:
        "200":
          description: The scan
          content: {application/json: {schema: {$ref: "#/components/schemas/Scan"}}}
        "404": {$ref: "#/components/responses/Problem"}
    delete:
      summary: Delete a scan and its file
      responses:
        "204": {description: Deleted}
        "404": {$ref: "#/components/responses/Problem"}
  /api/v1/scans/{id}/thumbnail.jpg:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: The scan's icon (or frame 0)
      responses:
        "200": {description: JPEG, content: {image/jpeg: {}}}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/scans/{id}/frames/{n}.jpg:
    parameters:
      - $ref: "#/components/parameters/Id"
      - {name: n, in: path, required: true, schema: {type: integer}}
    get:
      summary: Frame n's RGB image as stored
      responses:
        "200": {description: JPEG, content: {image/jpeg: {}}}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/scans/{id}/frames/{n}/depth.png:
    parameters:
      - $ref: "#/components/parameters/Id"
      - {name: n, in: path, required: true, schema: {type: integer}}
    get:
      summary: Frame n's depth, colour-mapped (turbo; black = no reading)
      responses:
        "200": {description: PNG, content: {image/png: {}}}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/maps:
    get:
      summary: List maps, newest first
      parameters:
        - {name: state, in: query, schema: {type: string, enum: [building, ready, failed, canceled, invalid]}}
      responses:
        "200": {description: "{\"maps\":[Map]}"}
        "400": {$ref: "#/components/responses/Problem"}
    post:
      summary: Build the map of a ready scan (202 at once; progress on the `maps` and `maps/<id>` topics)
      description: |
        The map row (state `building`) is stored before the answer; the build runs on the engine
        pool with the server's perception backend (`perception.backend`). It ends `ready`,
        `failed` (with `error` and `error_code`, e.g. `perception_unavailable` for the labels
        backend on a scan without ground truth) or `canceled`. A build still running when the
        server stops (or dies) ends `failed` with an error starting "interrupted".
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [scan_id]
              additionalProperties: false
              properties:
                scan_id: {type: string}
                options: {$ref: "#/components/schemas/MapOptions"}
      responses:
        "202":
          description: Accepted; `Location` names the map
          content: {application/json: {schema: {$ref: "#/components/schemas/Map"}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
        "503": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: One map (state, options, backend, build progress, summary)
      responses:
        "200":
          description: The map
          content: {application/json: {schema: {$ref: "#/components/schemas/Map"}}}
        "404": {$ref: "#/components/responses/Problem"}
    delete:
      summary: Delete a map and its files (a running build is canceled)
      responses:
        "204": {description: Deleted}
        "404": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/cancel:
    parameters: [{$ref: "#/components/parameters/Id"}]
    post:
      summary: Cancel a build (the map becomes `canceled` at once; the build stops at its next check)
      responses:
        "200":
          description: The canceled map
          content: {application/json: {schema: {$ref: "#/components/schemas/Map"}}}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/occupancy.png:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: The obstacle grid as a picture
      description: |
        One block of `scale` x `scale` pixels per cell, north (+y) up: free, obstacle and
        unexplored in three colours, light lines every metre of the map frame, a scale bar (bottom
        left) and a north arrow (top right). The image is width * scale by height * scale pixels
        (at most 16384 a side). A map that is not ready is a 409; one whose file turns out
        missing or corrupt becomes `invalid` and is a 409 too.
      parameters:
        - {name: scale, in: query, schema: {type: integer, minimum: 1, maximum: 32, default: 4}, description: pixels per cell}
        - name: overlay
          in: query
          schema: {type: string}
          description: "Comma-separated layers: `inflated` (the inflation margin), `voxels` (voxel colours from above), `plan:<plan_id>` (a plan preview of this map: start as a green disc, the pick path blue and the place path orange, each base goal as the base's 0.17 m circle with an arrow along its heading (+x of base_link) and a grey line to its target, targets as red crosses; at most 8). Unknown names are a 400 listing the valid ones; a plan that is unknown, of another map, or no longer kept (the server keeps the last planning.previews_kept in memory) is a 404 naming `overlay`."
      responses:
        "200": {description: PNG, content: {image/png: {}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/grid:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: The obstacle grid as JSON (for scripts)
      responses:
        "200":
          description: The grid
          content: {application/json: {schema: {$ref: "#/components/schemas/MapGrid"}}}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/points:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: Voxel positions and colours, binary (for the 3-D viewer); layout in MapPoints
      parameters:
        - {name: max_points, in: query, schema: {type: integer, minimum: 1, maximum: 20000000, default: 200000}}
      responses:
        "200":
          description: Points
          content: {application/octet-stream: {schema: {$ref: "#/components/schemas/MapPoints"}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/query:
    parameters: [{$ref: "#/components/parameters/Id"}]
    post:
      summary: Text -> ranked object candidates over a ready map
      description: |
        Splits the text into object, colour word, relation (on, in, near, from, next to) and
        anchor; scores every voxel embedding against the object text with the server's encoder;
        joins voxels above the encoder's voxel floor that detections covered about as often as
        the map's voxels typically are into candidates; scores colour words against the voxels'
        measured colour (CIELAB); resolves relations as OK-Robot (top-10 object candidates, the
        one standing best to an anchor candidate: over its footprint for on/in/from, nearest box
        for near/next to). A leading room word of a phrase that matches nothing whole is read as
        a place ("kitchen sink" -> sink), and a room as the anchor narrows nothing; `reason` says
        so. `status` is `found`, `ambiguous` (several distinct candidates score alike: choose
        one) or `not_found` (no candidate reaches `threshold`, the encoder's found similarity
        unless `min_similarity` is given), with `reason` in words. Candidates are in the map frame (metres). A map
        built by another encoder than the server's is 409 `encoder_mismatch` naming both; a
        geometry-only map is 409 `conflict`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [text]
              additionalProperties: false
              properties:
                text: {type: string, maxLength: 500, example: "the red mug on the kitchen table"}
                k: {type: integer, minimum: 1, maximum: 50, default: 5}
                min_similarity: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: "default: the encoder's"}
      responses:
        "200":
          description: |
            `{"query_id", "map_id", "text", "status", "reason", "parsed": {object, color, relation,
            anchor, anchor_color}, "best_similarity", "threshold", "frame": "map", "candidates":
            [{center, min, max, score, similarity, color_match?, anchor_distance_m?, rgb, voxels,
            points, best_view: {frame, score, box}, thumbnail}], "anchor"?}`
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/plan:
    parameters: [{$ref: "#/components/parameters/Id"}]
    post:
      summary: A pick-and-drop plan preview on a ready map, without a robot
      description: |
        Queries `pick` and `place` as POST .../query does; the pick target is the best
        candidate's centre, the place target the drop point over the best receptacle candidate
        (its centre in x, y, 0.2 m over the top of its voxels in z). For each target: the base
        goal (the method's placement score in metres over free cells reachable from the start,
        the arm (-y of base_link) facing the target, the best-scoring candidate from which the
        Stretch IK reaches the target), then the A* path (obstacle-proximity cost, line-of-sight
        smoothing, waypoints with headings) from `start` (pick) or from the pick base goal
        (place; from `start` when the pick leg has none). Every expected failure is a `reason`
        of its leg with status 200: `not_found`, `ambiguous` (choose a candidate and ask again
        with a more precise text), `start_outside_grid`, `start_blocked`, `goal_unreachable`,
        `no_free_cell_near_target`, `target_out_of_reach` (with the IK's report). Computed on
        the engine pool; the answer is kept in memory under `plan_id` (the last
        planning.previews_kept, default 64, per server; a restart forgets them) for the overlay
        `occupancy.png?overlay=plan:<plan_id>`. Map frame, metres, radians. A map that is not
        ready is 409; a geometry-only map or one built by another encoder is 409
        (`conflict` / `encoder_mismatch`); without the Stretch model (config/stretch.urdf or
        $OKROBOT_URDF) the route is 503.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [pick, place, start]
              additionalProperties: false
              properties:
                pick: {type: string, minLength: 1, maxLength: 500, example: "blue mug"}
                place: {type: string, minLength: 1, maxLength: 500, example: "kitchen sink"}
                start:
                  type: object
                  required: [x, y]
                  additionalProperties: false
                  description: the robot's base pose in the map frame (yaw is not used by the planners)
                  properties:
                    x: {type: number, minimum: -10000, maximum: 10000}
                    y: {type: number, minimum: -10000, maximum: 10000}
                    yaw: {type: number, default: 0}
      responses:
        "200":
          description: The preview
          content: {application/json: {schema: {$ref: "#/components/schemas/PlanPreview"}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
        "503": {$ref: "#/components/responses/Problem"}
  /api/v1/maps/{id}/candidates/{n}.jpg:
    parameters:
      - {$ref: "#/components/parameters/Id"}
      - {name: n, in: path, required: true, schema: {type: integer, minimum: 0, maximum: 49}}
      - {name: query, in: query, required: true, schema: {type: string}, description: "the query_id of a query answer (the last 256 are kept)"}
    get:
      summary: Candidate n's best view, cropped around its box from the scan frame
      responses:
        "200": {description: JPEG, content: {image/jpeg: {}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
  /api/v1/jobs:
    get:
      summary: List jobs, newest first
      parameters:
        - {name: state, in: query, schema: {type: string, enum: [queued, executing, canceling, succeeded, failed, canceled]}}
        - {name: map_id, in: query, schema: {type: string}}
        - {name: page_token, in: query, schema: {type: string}}
        - {name: page_size, in: query, schema: {type: integer, minimum: 1, maximum: 500, default: 50}}
      responses:
        "200":
          description: "{\"jobs\":[Job],\"next_page_token\":\"\"}"
        "400": {$ref: "#/components/responses/Problem"}
        "401": {$ref: "#/components/responses/Problem"}
    post:
      summary: Create a pick-and-drop job (202 at once; it runs when the robot is free)
      description: |
        The job row and its first event are stored before the answer. One robot runs one job at
        a time; the others wait FIFO (jobs.queue_limit). Refused with 409 problem+json whose
        `gate` names why: runstopped, not_homed, low_battery, robot_link_lost (robot not
        connected), not_aligned (no POST /robot/alignment for this map); 409 for a map that is not
        ready or is geometry-only; 409 encoder_mismatch for a map built by another encoder.
        `Idempotency-Key` (1..255 visible ASCII): a retry with the same key and body within
        jobs.idempotency_ttl_h replays the first answer (header `Idempotent-Replayed: true`); the
        same key with another body is 422 naming Idempotency-Key.
      parameters:
        - {name: Idempotency-Key, in: header, schema: {type: string, maxLength: 255}}
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [map_id, pick, place]
              additionalProperties: false
              properties:
                map_id: {type: string}
                pick: {type: string, maxLength: 500, example: blue mug}
                place: {type: string, maxLength: 500, example: kitchen sink}
                confirm: {$ref: "#/components/schemas/ConfirmedTarget"}
                confirm_place: {$ref: "#/components/schemas/ConfirmedTarget"}
      responses:
        "202":
          description: The job, state queued (Location names it)
          content: {application/json: {schema: {$ref: "#/components/schemas/Job"}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
        "422": {$ref: "#/components/responses/Problem"}
        "503": {$ref: "#/components/responses/Problem"}
  /api/v1/jobs/{id}:
    parameters: [{$ref: "#/components/parameters/Id"}]
    get:
      summary: One job, with its history (`events`) and webhook deliveries (`webhooks`)
      responses:
        "200":
          description: The job
          content: {application/json: {schema: {$ref: "#/components/schemas/Job"}}}
        "404": {$ref: "#/components/responses/Problem"}
  /api/v1/jobs/{id}/cancel:
    parameters: [{$ref: "#/components/parameters/Id"}]
    post:
      summary: Cancel a job
      description: A queued job becomes canceled at once; an executing one canceling, then canceled when the task has stopped the robot (about a control period). A finished or canceling job is 409.
      responses:
        "200":
          description: The job after the change
          content: {application/json: {schema: {$ref: "#/components/schemas/Job"}}}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/status:
    get:
      summary: Flat status for home automation (idle, busy, error, offline)
      responses:
        "200":
          description: Status
          content: {application/json: {schema: {$ref: "#/components/schemas/Status"}}}
  /api/v1/robot:
    get:
      summary: Robot state (link, connected, mode, runstopped, homed, battery, odom pose, joints)
      responses:
        "200":
          description: State; with robot.link none, connected is false
          content: {application/json: {schema: {$ref: "#/components/schemas/RobotState"}}}
  /api/v1/robot/stop:
    post:
      summary: Stop the robot (zero velocity, cancel the active trajectory, stop_the_robot); a running job is canceled
      responses:
        "200": {description: "{\"stopped\":true,\"canceled_job\":id|null,\"robot\":RobotState}"}
        "503": {$ref: "#/components/responses/Problem"}
  /api/v1/robot/camera.png:
    get:
      summary: The head camera's next colour frame as a PNG (what the robot sees now)
      responses:
        "200": {description: The frame, content: {image/png: {}}}
        "503": {$ref: "#/components/responses/Problem"}
        "504": {$ref: "#/components/responses/Problem"}
  /api/v1/robot/alignment:
    post:
      summary: Tell the server where the robot stands in a map (the map-to-odom alignment)
      description: |
        Either two floor points of the map (`stand`: where the robot stands, `face`: a point it
        faces, at least 5 cm apart; the web page's `points: [stand, face]` is the same) or a
        `pose` {x, y, yaw}. The robot's current odom pose is recorded with it, so map <- odom is
        known from then on. One alignment per map (a new one replaces it; 201 for the first, 200
        after); stored before the answer; shown by GET /robot under `alignment`. The stand point
        must lie on the map's grid and not in an obstacle cell (400 naming the field).
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              required: [map_id]
              additionalProperties: false
              properties:
                map_id: {type: string}
                stand: {type: object, properties: {x: {type: number}, y: {type: number}}}
                face: {type: object, properties: {x: {type: number}, y: {type: number}}}
                points: {type: array, minItems: 2, maxItems: 2, items: {type: object, properties: {x: {type: number}, y: {type: number}}}}
                pose: {$ref: "#/components/schemas/Pose2D"}
      responses:
        "200": {description: Replaced, content: {application/json: {schema: {$ref: "#/components/schemas/Alignment"}}}}
        "201": {description: Stored, content: {application/json: {schema: {$ref: "#/components/schemas/Alignment"}}}}
        "400": {$ref: "#/components/responses/Problem"}
        "404": {$ref: "#/components/responses/Problem"}
        "409": {$ref: "#/components/responses/Problem"}
  /api/v1/debug/jobs/hold:
    post:
      summary: "Test only (server.debug_routes: true): {\"hold\": true} keeps queued jobs waiting; false releases them"
      responses:
        "200": {description: "{\"hold\":bool,\"queued\":N}"}
  /api/v1/debug/publish:
    post:
      summary: "Test only (server.debug_routes: true): publish events on a topic"
      responses:
        "200": {description: "{\"topic\":...,\"last_seq\":N}"}
