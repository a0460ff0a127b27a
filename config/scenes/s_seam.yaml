# An S-shaped butt seam with a 1-2 mm gap: two steel plates flush with each
# other (one plane with a gap), tilted 15 degrees about x like plate.yaml so
# the projector's mirror reflection falls outside the cameras' view. The gap's
# centre curve runs along the plate's local y (robot y, seen from the head
# along the image columns): x = 26 sin(2 pi y / 250) over y = -125..125, one
# S of about 275 mm, at most 33 degrees off robot y; the gap widens linearly
# from 1 mm (y = -125) to 2 mm (y = +125). A dark backing bar (100 x 270 mm,
# albedo 0.03) 4 mm below the plates shows through the gap; there is nothing
# else behind the plates. Robot base frame, mm. Truth: the seam (gap centre
# on the plate surface, with its width).
name: s_seam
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
seams:
  - type: butt
    gap_of: 0
