-- 03-views: the main inputs and outputs of specimens and results as columns, for sqlite3,
-- pandas and DuckDB (docs/STORE.md, "Querying it"). Views only: no stored byte changes.

-- One row per specimen (packed or cured): its aggregate's draw, its formwork and pour, and for
-- a cured one its cure. A cured specimen's pour is its packed parent's.
CREATE VIEW specimens_v AS
SELECT
    s.id,
    json_extract(s.meta_json, '$.state') AS state,
    json_extract(s.meta_json, '$.aggregate') AS aggregate,
    json_extract(a.meta_json, '$.params.grading.name') AS grading,
    json_extract(a.meta_json, '$.params.cut_mm') AS cut_mm,
    json_extract(a.meta_json, '$.params.seed') AS aggregate_seed,
    json_extract(a.meta_json, '$.params.density_g_per_mm3') AS density_g_per_mm3,
    json_extract(s.meta_json, '$.formwork.spec') AS formwork,
    json_extract(s.meta_json, '$.formwork.shape') AS shape,
    json_extract(s.meta_json, '$.formwork.area_mm2') AS area_mm2,
    json_extract(s.meta_json, '$.params.seed') AS pack_seed,
    json_extract(p.meta_json, '$.report.count') AS count,
    json_extract(p.meta_json, '$.report.fill_height_mm') AS fill_height_mm,
    json_extract(p.meta_json, '$.report.phi_bulk') AS phi_bulk,
    json_extract(s.meta_json, '$.cure_params.k_mpa') AS k_mpa,
    json_extract(s.meta_json, '$.cure_params.kappa') AS kappa,
    json_extract(s.meta_json, '$.cure_params.mu') AS mu,
    json_extract(s.meta_json, '$.cure_report.contacts_after') AS bonds,
    json_extract(s.meta_json, '$.cure_report.contacts_lost') AS bonds_lost,
    json_extract(s.meta_json, '$.cure_report.keeps_shape') AS keeps_shape,
    s.created_utc
FROM objects AS s
LEFT JOIN objects AS a ON a.id = json_extract(s.meta_json, '$.aggregate')
LEFT JOIN objects AS p ON p.id = coalesce(json_extract(s.meta_json, '$.packed'), s.id)
WHERE s.kind = 'specimen';

-- One row per load result: the specimen, the case and the main outputs (null where a value
-- does not apply to the case).
CREATE VIEW results_v AS
SELECT
    r.id,
    json_extract(r.meta_json, '$.specimen') AS specimen,
    json_extract(r.meta_json, '$.aggregate') AS aggregate,
    json_extract(r.meta_json, '$.shape') AS shape,
    json_extract(r.meta_json, '$.case.kind') AS kind,
    json_extract(r.meta_json, '$.case_name') AS case_name,
    json_extract(r.meta_json, '$.report.count') AS count,
    json_extract(r.meta_json, '$.report.h0_mm') AS h0_mm,
    json_extract(r.meta_json, '$.report.peak_stress_mpa') AS peak_stress_mpa,
    json_extract(r.meta_json, '$.report.strain_at_peak') AS strain_at_peak,
    json_extract(r.meta_json, '$.report.e_mpa') AS e_mpa,
    json_extract(r.meta_json, '$.report.e_platen_mpa') AS e_platen_mpa,
    json_extract(r.meta_json, '$.report.poisson_ratio') AS poisson_ratio,
    json_extract(r.meta_json, '$.report.broken') AS broken,
    json_extract(r.meta_json, '$.report.transits_to_peak') AS transits_to_peak,
    json_extract(r.meta_json, '$.report.wall_s') AS wall_s,
    r.created_utc
FROM objects AS r
WHERE r.kind = 'result';
