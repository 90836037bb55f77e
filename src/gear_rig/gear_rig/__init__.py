"""gear_rig: the rig description and the geometry of its gear pair (ROS-free).

Modules:
    rig: the rig YAML file (schema, validation, defaults: the paper's Table 1 in
        ``rigs/table1.yaml``) and its frozen dataclasses, :class:`rig.Rig` first.
    geometry: the closed-form involute geometry derived once from a rig
        (``rig.geometry``), contact zones and the contact position on the line of action.

Everything above it (the model in ``gear_sim``, the monitor in ``gear_te_monitor``) takes a
:class:`rig.Rig`; nothing here imports ROS.
"""
