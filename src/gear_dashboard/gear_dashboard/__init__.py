"""Live browser dashboard of the gear rig monitor (issue 12 item 1).

``rig_view``: what one rig's view holds, built from messages (ROS-free); ``pinion``: the
pinion picture's geometry; ``page``: the Bokeh document of the page; ``server``: the Bokeh
server on a loopback port; ``dashboard_node``: the thin ROS node.
"""
