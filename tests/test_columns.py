"""The results CSV's header follows from the episode result's fields (``EpisodeResult``), and
stays the header the shipped sweeps have always had."""

from __future__ import annotations

import dataclasses

from apf_mj.episode import EpisodeResult
from apf_mj.sweep import TIMING_COLUMNS, columns, load_sweep

#: ``columns(load_sweep("sweep_sphere"))`` as the hand-written list gave it before the columns
#: were derived from EpisodeResult: the header (in a results folder's fingerprint) is unchanged.
SWEEP_SPHERE_HEADER = (
    "episode variant variant_label start_index task_rows goal_x goal_y goal_z goal_qw "
    "goal_qx goal_qy goal_qz obstacle0_type obstacle0_center_x obstacle0_center_y "
    "obstacle0_center_z obstacle0_radius draws problem_note start_q1 start_q2 start_q3 "
    "start_q4 start_q5 start_q6 outcome reason steps sim_time final_position_error "
    "final_orientation_error contacts contact_steps first_contact_time floor_contacts "
    "min_clearance min_clearance_link max_tracking_error local_minima escapes path_length "
    "planner_step_us_p50 planner_step_us_p98 planner_step_us_mean planner_step_us_max "
    "wall_time final_q1 final_q2 final_q3 final_q4 final_q5 final_q6"
).split()


def test_sweep_sphere_header_is_unchanged():
    assert columns(load_sweep("sweep_sphere")) == SWEEP_SPHERE_HEADER


def test_every_result_field_is_a_column():
    """A field added to EpisodeResult becomes a column by itself (flattened), none by hand."""
    header = columns(load_sweep("sweep_sphere"))
    for f in dataclasses.fields(EpisodeResult):
        if f.name in ("scenario", "start_index", "mode", "start_q"):
            continue
        assert any(c == f.name or c.startswith(f.name) for c in header), f.name
    assert set(TIMING_COLUMNS) <= set(header)
