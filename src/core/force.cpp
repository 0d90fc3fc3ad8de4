// placeholder until the force helper lands
