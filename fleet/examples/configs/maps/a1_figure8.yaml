# a1_figure8: figure-8 corridor world, 20 m x 12 m, 1.8 m corridors, two loops sharing a middle corridor.
# Drawn by scripts/draw_maps.py (do not edit; change the script and rerun it).
# 0 = wall, 254 = free, 205 = unknown; image row 0 is the top (ROS map_server).
# Suggested searcher start poses [x_m, y_m, theta_deg]: [8.50, 1.10, 180], [11.50, 1.10, 0]
image: a1_figure8.png
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
