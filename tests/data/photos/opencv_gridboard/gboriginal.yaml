# gboriginal.jpg: OpenCV's ArUco GridBoard tutorial board, 5 x 7 markers of its own dictionary
# (tutorial_dict.yml, beside this file), 40 mm markers 10 mm apart (the tutorial's
# GridBoard::create(5, 7, 0.04, 0.01, dictionary) of OpenCV 3.x, which this print fits)
distance_m: 1.0
gridboard:
  dictionary: tutorial_dict.yml
  markers_x: 5
  markers_y: 7
  marker_length_m: 0.04
  separation_m: 0.01
