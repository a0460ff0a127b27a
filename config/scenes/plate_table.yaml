# A rectangular steel plate (250 x 180 x 10 mm) lying on a matte table, all
# four edges in view. Table and plate are tilted 12 degrees about x so the
# projector's mirror highlight on the plate falls outside the cameras' view.
# Robot base frame, mm. Truth for the workpiece model: the plate's top face
# (250 x 180) and the table plane.
name: plate_table
objects:
  - type: plane
    size_mm: [700, 600]
    position_mm: [0, 0, -40]
    rotation_deg: [12, 0, 0]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: box
    size_mm: [250, 180, 10]
    position_mm: [0, -1.04, -35.109]       # on the table: table point + 5 mm along its normal
    rotation_deg: [12, 0, 0]
    material: {albedo: 0.45, specular: 0.25, shininess: 300}
