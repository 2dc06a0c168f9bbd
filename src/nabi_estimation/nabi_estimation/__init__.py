"""NABi-2 state estimation: error-state EKF fusing IMU and leg kinematics (Bloesch et al. 2012),
proprioceptive contact detection, the kinematic baseline estimator, and the estimator node."""
