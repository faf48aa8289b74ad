# b1_office: 24 m x 20.5 m office: a ring of 1.8 m corridors, 19 rooms off it behind 1 m doors.
# Drawn by scripts/draw_maps.py (do not edit; change the script and rerun it).
# 0 = wall, 254 = free, 205 = unknown; image row 0 is the top (ROS map_server).
# Suggested searcher start poses [x_m, y_m, theta_deg]: [11.00, 5.75, 180], [13.00, 5.75, 0]
image: b1_office.png
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
