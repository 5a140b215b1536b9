"""What the routes call: one module per resource, each function one use case.

A service takes the app's shared state and a session, does the work (store calls, the numeric core,
blob writes with their rollback), commits, publishes the matching event and returns a contract model.
Routes stay glue: parse the request, call one service function, return its answer.

    notify    one function per WebSocket event kind (the only callers of `Hub.publish`)
    jobs      submit a scan, claim, heartbeat, complete, fail, read a job
    labels    create, patch, delete labels (with their `labels.changed` events)
    products  object models (built, cached on the app state), orientation, the ring view, the face
    scans     the upload: decode, check, write blobs and the row together or neither
    grids     the grid seam: contract GridSpec <-> the core's Grid, and template lookup
"""
