"""Paper Sec. V-B on the iCub (Fig. 4): two hand targets reached at different times, hip fixed."""
