"""State estimation of M from IMU, wheel odometry and pose fixes (DESIGN 16); no rclpy."""
from wmr_adp_control.estimation.estimator import Estimator, SENSORS, Update
from wmr_adp_control.estimation.params import ESTIMATOR_SPECS, EstimatorParams, params_from

__all__ = ['Estimator', 'Update', 'SENSORS', 'EstimatorParams', 'ESTIMATOR_SPECS',
           'params_from']
