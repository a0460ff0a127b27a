# s_seam.yaml with an obstacle: a clamp bar (10 x 56 x 8 mm) 80 mm above the
# plates' centre (516-524 mm from the head: at the near end of the working
# range, it gets little depth), between the projector (head [0, -30, 0] =
# robot [0, 30, 600]) and the seam, turned to follow the S's nearly straight
# middle part. Its projector shadow covers the middle of the seam (robot y
# -27..29, 68 of its 275 mm); neither camera's view of the seam passes the bar
# (2 mm to spare on each side), so the seam is seen there, only unlit. Robot
# base frame, mm.
name: s_seam_shadow
objects:
  - type: plane                           # the two plates, gap between them
    size_mm: [420, 250]
    position_mm: [0, 0, 0]
    rotation_deg: [15, 0, 0]
    material: {albedo: 0.45, specular: 0.30, shininess: 300}
    gap: {offset_mm: 0, amplitude_mm: 26, period_mm: 250, phase_deg: 0, width_start_mm: 1.0, width_end_mm: 2.0}
  - type: plane                           # dark backing bar under the seam, 4 mm below along the plate normal
    size_mm: [100, 270]
    position_mm: [0, 1.035, -3.864]
    rotation_deg: [15, 0, 0]
    material: {albedo: 0.03, specular: 0.02, shininess: 20}
  - type: box                             # clamp bar on the projector's line to the seam's middle
    size_mm: [10, 56, 8]
    position_mm: [2, 4, 80]
    rotation_deg: [0, 0, -33.16]
    material: {albedo: 0.30, specular: 0.10, shininess: 50}
seams:
  - type: butt
    gap_of: 0
