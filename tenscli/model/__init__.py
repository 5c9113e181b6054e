"""The structure: YAML spec (:mod:`.spec`), loading (:mod:`.load`), the numeric
model (:mod:`.structure`) and kinematics (:mod:`.kinematics`)."""
