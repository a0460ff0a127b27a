# A butt seam between two pipes of equal diameter (radius 55 mm): one cylinder,
# axis along robot x, with a circumferential 1.5 mm gap at robot x = 10 (near
# the image centre). The pipes lie on a matte table; seen from the head the
# ring's upper part runs along robot y. Through the gap the cameras look at
# the inside of the far wall, which the projector does not light: a dark ring.
# Robot base frame, mm. Truth: the ring (gap centre on the outer surface).
name: pipe_butt
objects:
  - type: plane                           # table, the pipes lie on it
    size_mm: [900, 800]
    position_mm: [0, 0, -95]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: cylinder                        # both pipes, local z = robot x
    radius_mm: 55
    length_mm: 400
    position_mm: [0, 0, -40]
    rotation_deg: [0, 90, 0]
    material: {albedo: 0.45, specular: 0.2, shininess: 200}
    gap: {z_mm: 10, width_mm: 1.5}
seams:
  - type: butt
    gap_of: 1
