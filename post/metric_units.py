"""The SI unit of every rattle metric (``rattle.post.metrics``), importable without numpy:
the study command's parser needs them, and ``rattle --help`` must stay quick."""

#: the SI unit of every metric of a gear mesh (X in m, F in N)
METRIC_UNITS = {
    "entries": "1", "entries_drive": "1", "entries_coast": "1", "entry_rate": "1/s",
    "impacts": "1", "impacts_drive": "1", "impacts_coast": "1", "impact_rate": "1/s",
    "contact_force_peak": "N",
    "v_impact_mean": "m/s", "v_impact_max": "m/s", "v_impact_rms": "m/s",
    "impact_energy": "J", "rattle_power": "W", "force_peak": "N", "force_rms": "N",
    "force_std": "N", "impulse_per_impact": "N*s", "separation_fraction": "1",
}
#: metric units of a pair whose clearance is an angle (``clearance_unit = "rad"``, e.g. the
#: backlash block): its X is in rad, its force a torque
ANGULAR_METRIC_UNITS = {**METRIC_UNITS, "v_impact_mean": "rad/s", "v_impact_max": "rad/s",
                        "v_impact_rms": "rad/s", "force_peak": "N*m", "force_rms": "N*m",
                        "force_std": "N*m", "impulse_per_impact": "N*m*s",
                        "contact_force_peak": "N*m"}
