# Hard surface: strong ambient light and a welding arc's glow. The steel block
# on the matte table of box.yaml under three times the rig's ambient light,
# and a bright point glow 40 mm above the table beside the block (an arc
# burning nearby): it lights the table and the block's near face in every
# frame alike, the dark frame included, and casts the block's shadow. Near it
# the pattern's swing rides on a large constant level and clips. Tests the
# matcher's normalization against a strong, uneven offset. Robot base frame, mm.
name: hard_glow
objects:
  - type: plane
    size_mm: [1200, 1000]
    position_mm: [0, 0, -40]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: box
    size_mm: [160, 120, 60]
    position_mm: [20, 10, -10]
    rotation_deg: [0, 0, 15]
    material: {albedo: 0.45, specular: 0.3, shininess: 300}
environment:
  ambient: 0.12                  # fraction of full projector white (the rig's: 0.04)
  glow:
    position_mm: [150, -90, 0]   # robot frame: 40 mm above the table, beside the block's corner
    power: 0.012                 # irradiance at 600 mm, fraction of full white: 0.43 at 100 mm
