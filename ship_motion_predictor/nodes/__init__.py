"""Thin rclpy nodes around the pure core. Each module has a ``main()`` used by ros2 run."""
