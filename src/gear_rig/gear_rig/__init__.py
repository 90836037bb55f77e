"""gear_rig: the rig description and the geometry of its gear pair (ROS-free).

Modules:
    rig: the frozen dataclasses of a rig, :class:`rig.Rig` first, and loading them from
        the YAML file (default: the paper's Table 1 in ``rigs/table1.yaml``).
    schema: the YAML schema (presets, field specifications) and its validation
        (``RigError``, ``RigWarning``).
    geometry: the closed-form involute geometry derived once from a rig
        (``rig.geometry``), contact zones and the contact position on the line of action.

Everything above it (the model in ``gear_sim``, the monitor in ``gear_te_monitor``) takes a
:class:`rig.Rig`; nothing here imports ROS.
"""
