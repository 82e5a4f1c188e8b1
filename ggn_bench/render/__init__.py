"""Pictures of grasps: the hand's collision geometry posed on the object, drawn with matplotlib."""
