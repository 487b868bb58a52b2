"""The results CSV's header follows from the episode result's fields (``EpisodeResult``), the
problem's feasibility label (``FEASIBILITY_COLUMNS``), the settings the variants set and the
provenance (``PROVENANCE_COLUMNS``), and changes only deliberately."""

from __future__ import annotations

import dataclasses

from apf_mj.episode import EpisodeResult
from apf_mj.sweep import TIMING_COLUMNS, columns, load_sweep
from apf_mj.sweep.rows import FEASIBILITY_COLUMNS, PROVENANCE_COLUMNS, column_type

#: ``columns(load_sweep("sweep_sphere"))``. Until the global-planning work (issue 11) this was
#: the hand-written list from before the columns were derived from EpisodeResult. That work
#: changed it on purpose, in two places: the problem's feasibility label (``feasible``,
#: ``feasible_reason``, ``feasible_ms``, then ``feasible_margin``) after the start
#: configuration, and the new
#: EpisodeResult field ``global_queries`` at the end. The self-collision work (issue 12) added
#: ``self_contacts`` after ``floor_contacts``. Issue 14 (results people analyse) added, so that
#: a row says what produced it without parsing ``variant_label``: one column per planner setting
#: that some variant sets (``variant_algorithm``, ``variant_escape`` here: the variant's value,
#: else the base scenario's) after the keys, and the provenance ``sweep_name``,
#: ``sweep_fingerprint`` (12 hex digits of ``Sweep.fingerprint``) and ``apf_mj_version`` at the
#: end. Issue 13 (teleoperation) added the step time's ``planner_step_us_p99`` and, after
#: ``global_queries``, the tracking figures ``tracking_error_p50``, ``tracking_error_p95``,
#: ``tracking_lag`` and ``missed_ticks`` (empty for a fixed goal and an unpaced run). The
#: header is part of a results folder's fingerprint, so folders written before refuse to resume
#: (exit 2, "columns" named).
SWEEP_SPHERE_HEADER = (
    "episode variant variant_label start_index task_rows variant_algorithm variant_escape "
    "goal_x goal_y goal_z goal_qw "
    "goal_qx goal_qy goal_qz obstacle0_type obstacle0_center_x obstacle0_center_y "
    "obstacle0_center_z obstacle0_radius draws problem_note start_q1 start_q2 start_q3 "
    "start_q4 start_q5 start_q6 feasible feasible_reason feasible_ms feasible_margin outcome "
    "reason steps "
    "sim_time final_position_error "
    "final_orientation_error contacts contact_steps first_contact_time floor_contacts "
    "self_contacts min_clearance min_clearance_link max_tracking_error local_minima escapes "
    "path_length "
    "planner_step_us_p50 planner_step_us_p98 planner_step_us_p99 planner_step_us_mean "
    "planner_step_us_max "
    "wall_time final_q1 final_q2 final_q3 final_q4 final_q5 final_q6 global_queries "
    "tracking_error_p50 tracking_error_p95 tracking_lag missed_ticks "
    "sweep_name sweep_fingerprint apf_mj_version"
).split()


def test_sweep_sphere_header():
    """The header changed deliberately with the feasibility label, ``global_queries``,
    ``self_contacts``, the variant's settings and the provenance (see SWEEP_SPHERE_HEADER); any
    other change fails here."""
    assert columns(load_sweep("sweep_sphere")) == SWEEP_SPHERE_HEADER
    assert set(FEASIBILITY_COLUMNS) <= set(SWEEP_SPHERE_HEADER)
    assert list(PROVENANCE_COLUMNS) == SWEEP_SPHERE_HEADER[-3:]


def test_every_result_field_is_a_column():
    """A field added to EpisodeResult becomes a column by itself (flattened), none by hand."""
    header = columns(load_sweep("sweep_sphere"))
    for f in dataclasses.fields(EpisodeResult):
        if f.name in ("scenario", "start_index", "mode", "start_q"):
            continue
        assert any(c == f.name or c.startswith(f.name) for c in header), f.name
    assert set(TIMING_COLUMNS) <= set(header)


def test_every_column_has_a_type():
    """Typed loading (pandas, polars) knows every column of every shipped sweep: a new column
    gets a type here (apf_mj.sweep.rows.column_type) or fails."""
    from apf_mj.resources import shipped

    for s in shipped():
        if s.kind != "sweep" or "parts" in s.path.read_text():
            continue
        header = columns(load_sweep(s.path))
        assert [c for c in header if column_type(c) is None] == [], s.name
