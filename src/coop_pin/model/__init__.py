"""The model layer: the robots registry (:mod:`.robots`), one arm (:mod:`.arm`) and its perturbed
copies (:mod:`.perturbation`), scenario files
(:mod:`.scenario`), the closed chain's kinematics (:mod:`.system`), grasp matrix and
constraints (:mod:`.grasp`), spatial helpers (:mod:`.spatial`), atomic files (:mod:`.files`), the
impedance parameters of one end effector (:mod:`.impedance_params`), the error types (:mod:`.errors`) and
the input checks every layer shares (:mod:`.checks`).
Nothing here imports another coop_pin layer."""
