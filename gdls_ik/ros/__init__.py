"""The ROS 2 side of gdls_ik: the only package that imports rclpy. Nodes here convert messages and call the core."""
