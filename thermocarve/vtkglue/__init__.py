"""The glue between numpy and VTK: array helpers (:mod:`.arrays`), views as VTK images
and scans as multiblocks (:mod:`.views`), and the one base class of every ThermoCarve
VTK algorithm (:mod:`.algorithm`)."""
