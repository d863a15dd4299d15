"""Live simulation without ROS: rod-tip samples in, line states to publish out.

``tip_input`` keeps and checks the stamped rod-tip samples; ``cast`` steps the core in
real time from them, with the input, overload and fault rules the node documents.
"""
