"""The synthetic rig: known shapes with exact ray casting (:mod:`.shapes`), the
deep-drawn cup with its strain and FEA shell (:mod:`.cup`), the car-body-sized drawn
panel (:mod:`.panel`), any triangle mesh as an object (:mod:`.mesh_object`), the scan simulator (:mod:`.scan_simulator`,
``thermocarve simulate``) and the renderer of heated calibration targets
(:mod:`.target_renderer`)."""
