# gbocclusion.jpg: a later print of the same board, gaps a tenth of a marker (the tutorial's
# create_board -w=5 -h=7 -l=100 -s=10), at the scale of gboriginal.yaml (40 mm markers; the
# print's size is not published)
distance_m: 1.0
gridboard:
  dictionary: tutorial_dict.yml
  markers_x: 5
  markers_y: 7
  marker_length_m: 0.04
  separation_m: 0.004
