"""ROS 2 layer of flycast_ros: the live node, bag writer and bag player.

Only ``node.py`` and ``play.py`` create rclpy nodes; ``tip_input.py`` and ``messages.py``
are pure functions and classes so that they can be tested without DDS.
"""
