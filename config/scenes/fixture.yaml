# A box-shaped fixture (100 x 80 x 70 mm) on a table, the table tilted
# (rx -22, ry 30 degrees) so that two side faces of the box face the head:
# its top corner (top + two sides) and its foot (two sides + table) each have
# all three planes in view. Robot base frame, mm.
name: fixture
objects:
  - type: plane
    size_mm: [300, 260]
    position_mm: [-10.181, -13.908, -32.634]  # (0, 0, -45) moved (-15, -15) in the table plane
    rotation_deg: [-22, 30, 0]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: box
    size_mm: [100, 80, 70]
    position_mm: [35.067, 27.019, -34.263]  # table point (25, 15) + 35 mm along its normal
    rotation_deg: [-22, 30, 0]
    material: {albedo: 0.42, specular: 0.2, shininess: 200}
