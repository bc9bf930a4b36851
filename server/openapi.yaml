openapi: 3.0.3
info:
  title: knitd HTTP/JSON front
  version: "1"
  description: |
    The storefront's view of knitd (the same store as the gRPC API, proto/knitd/v1/knitd.proto).
    Every /v1 call needs `Authorization: Bearer KEY` (a storefront or admin key; storefronts see
    only their own jobs). Errors are JSON `{"error": {"code": "NOT_FOUND", "message": "..."}}` with
    the gRPC code name and an HTTP status: 400 INVALID_ARGUMENT, 401 UNAUTHENTICATED,
    403 PERMISSION_DENIED (also revoked keys), 404 NOT_FOUND (also jobs of other storefronts),
    409 FAILED_PRECONDITION / ABORTED, 429 RESOURCE_EXHAUSTED (upload size, mesh faces, rate),
    503 UNAVAILABLE (draining), 500 INTERNAL.
servers:
  - url: http://127.0.0.1:7480
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
  schemas:
    Error:
      type: object
      properties:
        error:
          type: object
          properties:
            code: {type: string, example: NOT_FOUND}
            message: {type: string}
    Artifact:
      type: object
      properties:
        name: {type: string, example: program.k}
        sha256: {type: string}
        size: {type: integer}
        machine: {type: string, description: "machine profile of program.k/report.json; empty if machine independent"}
    Job:
      type: object
      properties:
        id: {type: integer}
        state:
          type: string
          enum: [received, designing, designed, compiling, ready, claimed, fabricating, done, failed, cancelled]
        mesh_sha256: {type: string}
        mesh_format: {type: string, enum: [obj, off, ply, stl]}
        params: {type: object, description: canonical design parameters}
        machine: {type: string}
        idempotency_key: {type: string}
        customer_ref: {type: string}
        error: {type: string}
        created_at_ms: {type: integer}
        updated_at_ms: {type: integer}
        progress: {type: number, description: "GET /v1/jobs/{id}: the running stage's progress 0..1, -1 if none"}
        progress_stage: {type: string, description: "GET /v1/jobs/{id}: the stage reporting it (design, compile)"}
        progress_message: {type: string}
        artifacts:
          type: array
          items: {$ref: '#/components/schemas/Artifact'}
        created: {type: boolean, description: "POST only: false when the idempotency key named an existing job"}
security:
  - bearer: []
paths:
  /v1/machines:
    get:
      summary: The machine profiles an order can name (built in, then those shops defined)
      responses:
        "200":
          description: the profiles
          content:
            application/json:
              schema:
                type: object
                properties:
                  default: {type: string, description: "the profile orders naming none are compiled for"}
                  profiles:
                    type: array
                    items:
                      type: object
                      properties:
                        name: {type: string}
                        builtin: {type: boolean}
                        description: {type: string}
                        machine: {type: string, description: "the ;;Machine: header of its programs"}
                        gauge: {type: number}
                        carriers: {type: array, items: {type: string}}
                        needles:
                          type: object
                          nullable: true
                          properties: {min: {type: integer}, max: {type: integer}}
  /v1/jobs:
    post:
      summary: Submit an order (the body is the mesh file)
      parameters:
        - {name: file_name, in: query, schema: {type: string}, description: "e.g. sleeve.obj; the format comes from its extension"}
        - {name: format, in: query, schema: {type: string, enum: [obj, off, ply, stl]}}
        - name: params
          in: query
          schema: {type: string}
          description: |
            Design parameters as JSON: size_mm | scale, stitch_width, stitch_height, axis (x|y|z),
            closed (fiedler|axis), constraints (time constraints JSON), end (waste|drop|bind-off),
            decrease (plain|k2tog|ssk: the decreases' lean), rows (distance|incremental: rows as
            level sets of the distance from the start, or following the time function with short rows).
        - {name: idempotency_key, in: query, schema: {type: string}, description: "or the Idempotency-Key header"}
        - {name: customer_ref, in: query, schema: {type: string}}
        - {name: machine, in: query, schema: {type: string}, description: "machine profile to compile for; default the server's"}
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema: {type: string, format: binary}
      responses:
        "201": {description: created, content: {application/json: {schema: {$ref: '#/components/schemas/Job'}}}}
        "200": {description: "the idempotency key named this existing job", content: {application/json: {schema: {$ref: '#/components/schemas/Job'}}}}
        "400": {description: "bad mesh (message names the line, face or vertex) or parameters", content: {application/json: {schema: {$ref: '#/components/schemas/Error'}}}}
        "409": {description: "idempotency key used for a different order (ABORTED)"}
        "429": {description: "over the upload, face or rate limit"}
    get:
      summary: List the caller's jobs, newest first
      parameters:
        - {name: state, in: query, schema: {type: string}}
        - {name: page_token, in: query, schema: {type: integer}}
        - {name: page_size, in: query, schema: {type: integer, minimum: 1, maximum: 1000, default: 50}}
      responses:
        "200":
          description: one page
          content:
            application/json:
              schema:
                type: object
                properties:
                  jobs: {type: array, items: {$ref: '#/components/schemas/Job'}}
                  next_page_token: {type: integer, description: "0 when there are no more"}
  /v1/jobs/{id}:
    parameters:
      - {name: id, in: path, required: true, schema: {type: integer}}
    get:
      summary: A job with its artifacts
      responses:
        "200": {description: the job, content: {application/json: {schema: {$ref: '#/components/schemas/Job'}}}}
        "404": {description: no such job, or not the caller's}
    delete:
      summary: Cancel a job (a running stage stops at its next progress report)
      parameters:
        - {name: reason, in: query, schema: {type: string}}
      responses:
        "200": {description: the cancelled job, content: {application/json: {schema: {$ref: '#/components/schemas/Job'}}}}
        "409": {description: the job already ended}
  /v1/jobs/{id}/events:
    parameters:
      - {name: id, in: path, required: true, schema: {type: integer}}
      - {name: after, in: query, schema: {type: integer}, description: "resume after this event seq (or Last-Event-ID)"}
    get:
      summary: Server-Sent Events of the job's state changes, tasks and progress
      description: |
        Each event has `id:` (its seq), `event:` (state, progress, task, claim) and `data:` JSON
        {seq, job_id, at_ms, kind, state?, fraction?, stage?, message}. The stream ends with
        `event: end` once the job is done, failed or cancelled; comments keep idle streams alive.
      responses:
        "200": {description: the stream, content: {text/event-stream: {schema: {type: string}}}}
  /v1/jobs/{id}/artifacts/{name}:
    parameters:
      - {name: id, in: path, required: true, schema: {type: integer}}
      - {name: name, in: path, required: true, schema: {type: string, enum: [asm.json, knitgraph.json, traced.st, yarn.obj, design.json, pattern.svg, pattern.png, yarn.glb, program.k, report.json, timeline.svg]}}
      - {name: machine, in: query, schema: {type: string}, description: "for program.k/report.json/timeline.svg; default the job's machine"}
    get:
      summary: Download an artifact (ETag and X-Knitd-Sha256 are its sha256)
      responses:
        "200": {description: the bytes, content: {application/octet-stream: {schema: {type: string, format: binary}}}}
        "404": {description: "no such artifact yet (the message says the job's state)"}
  /:
    get:
      security: []
      summary: "The storefront web page (web/README.md); its files (/app.js, /style.css, /vendor/...) from knitd --web-dir"
      responses:
        "200": {description: the page, content: {text/html: {schema: {type: string}}}}
        "404": {description: no web page installed}
  /healthz:
    get:
      security: []
      summary: 200 while serving, 503 while draining
      responses:
        "200": {description: ok}
        "503": {description: draining}
  /metrics:
    get:
      security: []
      summary: Prometheus text format (requests by method and code, submits, upload bytes, workers, memory)
      responses:
        "200": {description: metrics, content: {text/plain: {schema: {type: string}}}}
