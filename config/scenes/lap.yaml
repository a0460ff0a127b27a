# A lap seam: an 8 mm plate (a box, 220 x 260 x 8 mm) lying on a larger plate,
# both tilted 15 degrees about x like plate.yaml (the projector's mirror
# reflection falls just beyond the plates' far edge). The upper plate's edge
# runs along robot y at x = -140; its edge face (toward +x) is lit and seen by
# both cameras (2 px wide in the left image, 7 px in the right one), and so is
# the corner where it meets the lower plate: both cameras lie on the face's
# side (x > -140). Robot base frame, mm. Truth: the line where the edge face
# meets the lower plate, over the whole edge.
name: lap
objects:
  - type: plane                           # lower plate, x -410..290
    size_mm: [700, 270]
    position_mm: [-60, 0, 0]
    rotation_deg: [15, 0, 0]
    material: {albedo: 0.45, specular: 0.25, shininess: 300}
  - type: box                             # upper plate: x -360..-140, 8 mm thick, on the lower one
    size_mm: [220, 270, 8]                 # as long as the lower plate: its ends make no second corner
    position_mm: [-250, -1.035, 3.864]    # (-250, 0, 0) + 4 mm along the lower plate's normal
    rotation_deg: [15, 0, 0]
    material: {albedo: 0.42, specular: 0.25, shininess: 300}
seams:
  - type: lap
    line: {from_mm: [-140, -130.403, -34.941], to_mm: [-140, 130.403, 34.941]}
