"""The model layer: the robots registry (:mod:`.robots`), one arm (:mod:`.arm`) and its perturbed
copies (:mod:`.perturbation`), scenario files
(:mod:`.scenario`), the closed chain's kinematics (:mod:`.system`), grasp matrix and
constraints (:mod:`.grasp`), spatial helpers (:mod:`.spatial`) and atomic files (:mod:`.files`).
Nothing here imports another coop_pin layer."""
