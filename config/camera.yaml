# Camera node (thesis 4.2.1, 5.1.4; DESIGN.md §1–5). Loaded by harness_learning.vision.clip_check
# .load_camera_config and, as private parameters, by camera_node (launch/camera.launch).
threshold: 15          # T of DESIGN §4 [grey levels, 0..255]: a pixel is "changed" where the
                       # blurred difference image R_F exceeds it
blur_kernel: 3         # [px] side of the square Gaussian kernel (odd) applied to R
blur_sigma: 1.5        # [px] standard deviation of that Gaussian
opening_kernel: 3      # [px] side of the square kernel of the morphological opening applied to
                       # a clip's crop of the mask before counting components (1 = no opening)
min_blob_area: 40      # [px] components smaller than this in a clip's crop are ignored (specks)
timeout: 2.0           # [s] wall time a get_mask request waits for a frame newer than itself
# Pixel rectangles in the top camera image (x right, y down, origin top-left; x, y of the
# top-left corner, width and height, all in px), named after the clips in config/board.yaml.
# These are the regions of the simulation's 640x480 top camera (World.clip_region_px with a
# 25 mm margin along the channel, so a bundle is seen entering and leaving the clip).
clip_regions:
  clip1: {x: 272, y: 247, width: 61, height: 29}   # World.clip_region_px("clip1", margin=0.025)
  clip2: {x: 439, y: 247, width: 67, height: 29}   # World.clip_region_px("clip2", margin=0.025)
