# A saddle joint: a branch pipe (radius 35 mm) meeting a header pipe
# (radius 60 mm, 360 mm long) at right angles, both lying on a table, both
# pipes' ends in view; the head looks down on the joint. Robot base frame,
# mm. Truth for the workpiece model: the two cylinders (and the table plane);
# for the seam evaluation: their intersection curve (the saddle weld).
name: saddle
objects:
  - type: plane
    size_mm: [900, 800]
    position_mm: [0, 0, -100]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: cylinder                          # header pipe, axis along x
    radius_mm: 60
    length_mm: 360
    position_mm: [0, -40, -40]
    rotation_deg: [0, 90, 0]
    material: {albedo: 0.45, specular: 0.2, shininess: 200}
  - type: cylinder                          # branch pipe, axis along y, from inside the header to y = 140
    radius_mm: 35
    length_mm: 180
    position_mm: [0, 50, -40]
    rotation_deg: [90, 0, 0]
    material: {albedo: 0.45, specular: 0.2, shininess: 200}
seams:                                      # the weld: where the branch meets the header
  - type: saddle
    intersection: [1, 2]
