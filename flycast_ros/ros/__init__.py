"""ROS 2 layer of flycast_ros: the live node, bag writer and bag player.

Only ``node.py`` and ``play.py`` create rclpy nodes; ``params.py`` and ``messages.py`` are
pure functions and classes so that they can be tested without DDS (the rod-tip input and
the node's stepping and fault rules are :mod:`flycast_ros.live`, outside this package).
"""
