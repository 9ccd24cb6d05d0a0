this is not a URDF at all
