# b2_tasc: 70 m x 19 m office building: two 2 m corridors joined into three loops, a lobby, 53 rooms and suites behind 1 m doors.
# Drawn by scripts/draw_maps.py (do not edit; change the script and rerun it).
# 0 = wall, 254 = free, 205 = unknown; image row 0 is the top (ROS map_server).
# Suggested searcher start poses [x_m, y_m, theta_deg]: [21.00, 5.35, 180], [25.00, 5.35, 0], [21.00, 13.65, 180], [25.00, 13.65, 0]
image: b2_tasc.png
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
