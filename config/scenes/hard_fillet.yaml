# Hard surface: a shiny fillet joint with interreflection. The geometry of
# fillet.yaml (two plates at 90 degrees, each 45 degrees to the vertical, the
# corner line along robot y at x = 0, z = -20, on a matte table), the plates
# polished steel (specular 0.5, shininess 200), and one bounce of the
# projector's light between the surfaces: each face shows the other's pattern
# as a diffuse glow brightest near the corner and, far stronger for stereo,
# as a blurred mirror image (the glossy term), which the two cameras see in
# different places. Robot base frame, mm. Truth: the corner line.
name: hard_fillet
objects:
  - type: plane                           # table
    size_mm: [700, 600]
    position_mm: [0, 0, -21]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: plane                           # left plate, x < 0, normal (1, 0, 1)/sqrt 2
    size_mm: [121, 300]
    position_mm: [-42.073, 0, 22.073]     # corner + 59.5 mm up its slope
    rotation_deg: [0, 45, 0]
    material: {albedo: 0.35, specular: 0.5, shininess: 200}
  - type: plane                           # right plate, x > 0, normal (-1, 0, 1)/sqrt 2
    size_mm: [120, 300]
    position_mm: [42.426, 0, 22.426]      # corner + 60 mm up its slope
    rotation_deg: [0, -45, 0]
    material: {albedo: 0.35, specular: 0.5, shininess: 200}
interreflection:
  diffuse_samples: 16                     # cosine-weighted hemisphere directions per pixel
  glossy_samples: 4                       # directions in the specular lobe about the mirror direction
  seed: 1
seams:
  - type: fillet
    line: {from_mm: [0, -150, -20], to_mm: [0, 150, -20]}
