# bench40: the paper's protocol set. Names only: the meshes come from the user's copies of
# CMapDataset (ContactDB + YCB, the 10 validation objects of GenDexGrasp / DRO-Grasp) and
# Google Scanned Objects (30 objects). Point the loaders at them with --cmap-dir / --gso-dir,
# GGN_CMAP_DIR / GGN_GSO_DIR or the config file (docs/objects.md).
name: bench40
description: paper protocol set, 10 CMapDataset validation objects + 30 Google Scanned Objects
objects:
  - cmap/contactdb+apple
  - cmap/contactdb+camera
  - cmap/contactdb+cylinder_medium
  - cmap/contactdb+rubber_duck
  - cmap/contactdb+door_knob
  - cmap/contactdb+water_bottle
  - cmap/ycb+baseball
  - cmap/ycb+pear
  - cmap/ycb+potted_meat_can
  - cmap/ycb+tomato_soup_can
  - gso/Cole_Hardware_Mug_Classic_Blue
  - gso/Room_Essentials_Bowl_Turquiose
  - gso/Threshold_Ramekin_White_Porcelain
  - gso/Threshold_Porcelain_Teapot_White
  - gso/Cole_Hardware_School_Bell_Solid_Brass_38
  - gso/Cole_Hardware_Mini_Honey_Dipper
  - gso/Weisshai_Great_White_Shark
  - gso/Kong_Puppy_Teething_Rubber_Small_Pink
  - gso/WHALE_WHISTLE_6PCS_SET
  - gso/3D_Dollhouse_Swing
  - gso/SNAIL_MEASURING_TAPE
  - gso/My_First_Rolling_Lion
  - gso/BlackBlack_Nintendo_3DSXL
  - gso/Nintendo_2DS_Crimson_Red
  - gso/JBL_Charge_Speaker_portable_wireless_wired_Green
  - gso/Philips_EcoVantage_43_W_Light_Bulbs_Natural_Light_2_pack
  - gso/5_HTP
  - gso/Black_Elderberry_Syrup_54_oz_Gaia_Herbs
  - gso/Marc_Anthony_True_Professional_Strictly_Curls_Curl_Defining_Lotion
  - gso/Shurtape_Gaffers_Tape_Silver_2_x_60_yd
  - gso/Ecoforms_Cup_B4_SAN
  - gso/Central_Garden_Flower_Pot_Goo_425
  - gso/Crayola_Crayons_24_count
  - gso/Perricone_MD_Face_Finishing_Moisturizer
  - gso/Spectrum_Wall_Mount
  - gso/KITCHEN_SET_CLASSIC_40HwCHfeG0H
  - gso/POUNDING_MUSHROOMS
  - gso/Toys_R_Us_Treat_Dispenser_Smart_Puzzle_Foobler
  - gso/Magnifying_Glassassrt
  - gso/Germanium_GE132
