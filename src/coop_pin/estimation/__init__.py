"""Chapter 4 and Appendix A: effects of biased grasps (:mod:`.grasp_uncertainty`), the estimators
of Appendix A (:mod:`.estimators`), excitation and identifiability (:mod:`.excitation`), the
SE(3) cascade on recorded runs (:mod:`.cascaded`) and its recursive, PE-gated counterpart for the
closed loop (:mod:`.recursive`), and the planar adaptive cooperation of
section 4.4 (:mod:`.planar`)."""
