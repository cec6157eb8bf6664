"""The graph's contract: topic names, message types and array layouts (no rclpy import here).

Everything that reads or writes our messages (the nodes, MCAP replay, plot, the bulk CDR codec)
takes names and layouts from this module, so that a live run and a replayed one agree.

Times: an input sample's time is its header stamp (JointState) or its arrival time (bare
Float64 pairs). The solver works in float seconds relative to the first sample of the stream,
`t_s = (stamp_ns - origin_ns) * 1e-9`, because float seconds since the epoch resolve only about
0.2 us. Outputs carry the input sample's stamp, in integer nanoseconds, unchanged.
"""

from __future__ import annotations

from piston_vib_core.core_types import SECONDARY_STEP_OUTPUTS
from piston_vib_core.engine.shaking import ENGINE_COLUMNS

# Inputs
JOINT_STATE_TOPIC = "crank/joint_state"  # sensor_msgs/msg/JointState: position=theta [rad],
#   velocity=omega [rad/s] (optional: empty list), effort=torque [N m]; joint chosen by name.
ANGLE_TOPIC = "crank/angle"  # std_msgs/msg/Float64 [rad], paired latest-value with torque
TORQUE_TOPIC = "crank/torque"  # std_msgs/msg/Float64 [N m]; a pair is emitted on each torque
PRESSURE_TOPIC = "cylinder/pressure"  # sensor_msgs/msg/FluidPressure [Pa], latest value used
BATCH_TOPIC = "crank/batch"  # std_msgs/msg/Float64MultiArray, row-major N x BATCH_IN_FIELDS

# Outputs
FORCE_TOPIC = "piston/force"  # std_msgs/msg/Float64MultiArray [Fx, Fy] in N
DISPLACEMENT_TOPIC = "piston/displacement"  # geometry_msgs/msg/Vector3Stamped x, y [m], z = 0
WRENCH_TOPIC = "piston/wrench"  # geometry_msgs/msg/WrenchStamped force.x = Fx, force.y = Fy [N],
#   the stamped twin of piston/force (Float64MultiArray has no header)
VELOCITY_TOPIC = "piston/velocity"  # geometry_msgs/msg/Vector3Stamped vx, vy [m/s], z = 0
BATCH_OUT_TOPIC = "piston/batch"  # std_msgs/msg/Float64MultiArray, row-major N x BATCH_OUT_FIELDS
CYCLE_TOPIC = "piston/cycle"  # std_msgs/msg/Float64MultiArray, one per completed engine cycle: row-major
#   bins x CYCLE_FIELDS (+ the model's extra outputs), dim[1].label names them (replay/cycles.py)
# The secondary model's (model:=secondary; docs/secondary.md):
SECONDARY_TOPIC = "piston/secondary"  # std_msgs/msg/Float64MultiArray, row-major N x SECONDARY_FIELDS: one row
#   per accepted sample (N rows for a crank/batch message)
CYCLE_SUMMARY_TOPIC = "piston/cycle_summary"  # std_msgs/msg/Float64MultiArray, once per completed cycle block:
#   the CYCLE_SUMMARY_FIELDS row, then its slap events (rows of SLAP_EVENT_FIELDS), see below
# An engine node (cylinders > 1): each cylinder's outputs under cylinder_K/ (`cylinder_prefix`), and
ENGINE_FORCES_TOPIC = "engine/forces"  # std_msgs/msg/Float64MultiArray, row-major N x ENGINE_FORCES_FIELDS
DIAGNOSTICS_TOPIC = "/diagnostics"  # diagnostic_msgs/msg/DiagnosticArray
# For the viewers (RViz2, Foxglove; docs/views.md), rate-limited (marker_rate_hz), in the frame marker_frame_id:
MARKERS_TOPIC = "piston/markers"  # visualization_msgs/msg/MarkerArray: bore, skirt, pin, rod, crank, text, slaps

DEFAULT_JOINT_NAME = "crank"
DEFAULT_FRAME_ID = "cylinder"
DEFAULT_MARKER_FRAME_ID = "engine"

# Float64MultiArray layouts: dim[0] = samples (size N, stride N*F), dim[1] = fields (size F,
# stride F); dim[1].label lists the fields in order, comma separated.
FORCE_FIELDS = ("Fx_N", "Fy_N")
FORCE_LAYOUT_LABEL = "Fx_N,Fy_N"
# Batched input: the time column is the sample's stamp as float seconds in the publisher's
# clock (use t relative to a fixed origin for high rates); the message header-less type means
# the output batch repeats t so rows stay matched.
BATCH_IN_FIELDS = ("t_s", "theta_rad", "omega_rad_s", "torque_n_m")
BATCH_IN_FIELDS_WITH_PRESSURE = (*BATCH_IN_FIELDS, "pressure_pa")
BATCH_OUT_FIELDS = ("t_s", "Fx_N", "Fy_N", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
SAMPLES_LABEL = "samples"
BATCH_OUT_LABEL = ",".join(BATCH_OUT_FIELDS)
# The outputs of one accepted sample, in the order the node builds and publishes them.
SAMPLE_TOPICS = (FORCE_TOPIC, WRENCH_TOPIC, DISPLACEMENT_TOPIC, VELOCITY_TOPIC)
# piston/cycle: crank_deg is the bin centre within the cycle [deg], t_s the time the crank was there
# (stamp clock, float seconds), then the per-sample outputs resampled at that angle.
CYCLE_FIELDS = ("crank_deg", "t_s", "Fx_N", "Fy_N", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
CYCLE_BINS_LABEL = "bins"
# piston/secondary: t_s is the sample's stamp as float seconds (for a batch: its t column, as piston/batch),
# then the secondary model's per-sample outputs (SI, units in the names; e = lateral displacement of a skirt
# end, + towards thrust; tilt + when the crown moves towards thrust; forces on the piston, + towards thrust;
# the friction force along the bore, + away from the crank; h_min the thinnest film, < 0 in asperity contact).
SECONDARY_FIELDS = ("t_s", *SECONDARY_STEP_OUTPUTS)
SECONDARY_LABEL = ",".join(SECONDARY_FIELDS)
# piston/cycle_summary: data = one row of CYCLE_SUMMARY_FIELDS (dims 0 and 1: a 1 x F table, so any reader of
# 2-dim layouts gets the block), then the cycle's slap events, E rows of SLAP_EVENT_FIELDS (dims 2 and 3,
# labelled CYCLE_EVENTS_LABEL and SLAP_EVENT_LABEL, E may be 0). t_s: the cycle's end, stamp clock [s];
# cycle: its index (720 deg from -360 deg of the model's cycle angle, counted from the run's start);
# min_film_side, side: +1 thrust, -1 anti-thrust; end: +1 top, -1 bottom; complete: 1 if the run covered
# the cycle from its start.
CYCLE_SUMMARY_FIELDS = (
    "t_s",
    "cycle",
    "duration_s",
    "complete",
    "slap_count",
    "transverse_kinetic_energy_j",
    "impact_velocity_max_m_per_s",
    "max_kinetic_energy_j",
    "friction_loss_j",
    "friction_loss_viscous_j",
    "friction_loss_boundary_j",
    "friction_loss_pin_j",
    "fmep_pa",
    "mean_friction_power_w",
    "min_film_m",
    "min_film_crank_deg",
    "min_film_side",
    "max_contact_pressure_pa",
    "max_contact_pressure_crank_deg",
    "max_abs_eps_top",
    "max_abs_eps_bottom",
    "max_tilt_rad",
)
CYCLE_SUMMARY_LABEL = ",".join(CYCLE_SUMMARY_FIELDS)
CYCLE_SUMMARY_ROWS_LABEL = "cycle"
SLAP_EVENT_FIELDS = ("crank_deg", "end", "side", "impact_velocity_m_per_s", "kinetic_energy_j")
SLAP_EVENT_LABEL = ",".join(SLAP_EVENT_FIELDS)
CYCLE_EVENTS_LABEL = "slap_events"
# every crossing of an end from one side to the other, impact or not (docs/secondary.md, section 7)
CROSSING_FIELDS = (
    "crank_deg",
    "end",
    "side",
    "peak_velocity_m_per_s",
    "peak_kinetic_energy_j",
    "approach_dissipation_j",
    "impact",
)
CROSSING_LABEL = ",".join(CROSSING_FIELDS)
CYCLE_CROSSINGS_LABEL = "crossings"

# engine/forces: the block's loads per sample (engine/shaking.py; t_s as piston/batch's, or the stamp [s])
ENGINE_FORCES_FIELDS = ENGINE_COLUMNS
ENGINE_FORCES_LABEL = ",".join(ENGINE_FORCES_FIELDS)


def cylinder_prefix(k: int) -> str:
    """Where cylinder k's topics live on an engine node: cylinder_K/ + today's names."""
    return f"cylinder_{k}/"


def cylinder_pressure_topic(k: int) -> str:
    """Cylinder k's measured pressure on an engine node (FluidPressure [Pa], paired as cylinder/pressure)."""
    return f"{cylinder_prefix(k)}pressure"


TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_FLOAT64 = "std_msgs/msg/Float64"
TYPE_FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
TYPE_FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
TYPE_VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
TYPE_WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TYPE_DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
TYPE_MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

INPUT_TOPICS = {
    JOINT_STATE_TOPIC: TYPE_JOINT_STATE,
    ANGLE_TOPIC: TYPE_FLOAT64,
    TORQUE_TOPIC: TYPE_FLOAT64,
    PRESSURE_TOPIC: TYPE_FLUID_PRESSURE,
    BATCH_TOPIC: TYPE_FLOAT64_MULTI_ARRAY,
}
OUTPUT_TOPICS = {
    FORCE_TOPIC: TYPE_FLOAT64_MULTI_ARRAY,
    DISPLACEMENT_TOPIC: TYPE_VECTOR3_STAMPED,
    WRENCH_TOPIC: TYPE_WRENCH_STAMPED,
    VELOCITY_TOPIC: TYPE_VECTOR3_STAMPED,
    BATCH_OUT_TOPIC: TYPE_FLOAT64_MULTI_ARRAY,
    CYCLE_TOPIC: TYPE_FLOAT64_MULTI_ARRAY,
}
# Published with model:=secondary only (recorded once they are), in addition to OUTPUT_TOPICS.
SECONDARY_MODEL_TOPICS = {
    SECONDARY_TOPIC: TYPE_FLOAT64_MULTI_ARRAY,
    CYCLE_SUMMARY_TOPIC: TYPE_FLOAT64_MULTI_ARRAY,
}
ALL_OUTPUT_TOPICS = {**OUTPUT_TOPICS, **SECONDARY_MODEL_TOPICS}
# The viewers' topic (published while marker_rate_hz > 0, recorded and replayed like the outputs; not in
# ALL_OUTPUT_TOPICS, whose topics carry numbers that export and plot read).
MARKER_TOPICS = {MARKERS_TOPIC: TYPE_MARKER_ARRAY}
