-- 01-init: the catalog of a vspec store. Objects live in Parquet files under objects/; this
-- database maps content ids to their files, recipe keys to content ids, and children to parents.

-- One row per stored object, named by its content id (hex SHA-256 of its canonical bytes).
CREATE TABLE objects (
    id          TEXT PRIMARY KEY,   -- content id
    kind        TEXT NOT NULL,      -- aggregate | specimen | case | result
    layout      TEXT NOT NULL,      -- canonical layout tag, e.g. vspec/aggregate/v1
    created_utc TEXT NOT NULL,      -- when it was first stored (ISO 8601, UTC); not hashed
    summary     TEXT NOT NULL,      -- one line for listings
    meta_json   TEXT NOT NULL       -- the stage's report, e.g. the sieve analysis
);
CREATE INDEX objects_kind ON objects (kind);

-- The Parquet tables of each object (an aggregate has one: particles).
CREATE TABLE object_tables (
    object_id TEXT NOT NULL REFERENCES objects (id),
    name      TEXT NOT NULL,        -- table name, e.g. particles
    file      TEXT NOT NULL UNIQUE, -- path relative to the store root
    rows      INTEGER NOT NULL,
    PRIMARY KEY (object_id, name)
);

-- Recipe key (SHA-256 of the canonical inputs) -> content id: work already done is found here.
CREATE TABLE recipes (
    key         TEXT PRIMARY KEY,
    object_id   TEXT NOT NULL REFERENCES objects (id),
    stage       TEXT NOT NULL,      -- aggregate | perturb | pack | ...
    recipe_json TEXT NOT NULL,      -- the inputs, readable
    created_utc TEXT NOT NULL
);
CREATE INDEX recipes_object ON recipes (object_id);

-- Lineage: which objects an object was made from.
CREATE TABLE lineage (
    child_id  TEXT NOT NULL REFERENCES objects (id),
    parent_id TEXT NOT NULL REFERENCES objects (id),
    role      TEXT NOT NULL,        -- e.g. source (a perturbed set's original)
    PRIMARY KEY (child_id, parent_id, role)
);
