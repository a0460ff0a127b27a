# Hard surface: the projector's mirror highlight in view. A shiny steel plate
# lying flat (untilted) 600 mm below the head, so each camera sees the
# projector's specular reflection near the image centre (left camera about
# robot (-37, 15, 0), right camera (37, 15, 0): a different spot of the plate
# for each). In the bright parts of the pattern frames and in the uniform
# frame the highlight saturates (255); in the dark parts of the same frames,
# and in the dark frame, it does not. Tests the matcher's saturation handling
# (matcher.saturation_dn) and what a half-clipped temporal sequence does to
# depth. Robot base frame, mm.
name: hard_specular
objects:
  - type: plane
    size_mm: [900, 800]
    position_mm: [0, 0, 0]
    material: {albedo: 0.45, specular: 0.6, shininess: 150}
