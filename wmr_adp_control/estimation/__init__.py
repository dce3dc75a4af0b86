"""State estimation of M from IMU, wheel odometry and pose fixes (DESIGN 16); no rclpy."""
