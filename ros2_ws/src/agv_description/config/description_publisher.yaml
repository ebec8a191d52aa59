description_publisher:
  ros__parameters:
    description_file: ''   # empty: share/agv_description/urdf/agv_cart.urdf
