"""gear_io: encoder data in and out of files and devices, without ROS (the rig side of I/O).

Modules:
    sources: one interface over rosbag2 directories, bare ``.mcap`` files and DAQ exports
        (CSV, NPZ); :func:`sources.open_recording` is the single entry point, used by the
        bridge's ``replay`` and by the monitor's ``diagnose``.
    recording, bag_reader, daq_reader: behind it, the shared interface (offset window,
        errors, ``scan``), the rosbag2 and mcap readers, the CSV and NPZ readers.
    bag_writer: writing synthetic or recorded batches to a rosbag2 bag (``make_bag``).
    frame: the counter-device frame (pack, unpack, stream resynchronisation, tick clock).
    emulator: a counter-device emulator streaming frames over UDP to 127.0.0.1.
"""
