"""The calibration (`sbr-codegen calibrate`): the settings the paper leaves open
(``open_settings``) fitted to its reported numbers by least squares on compiled runs
(``evaluate``, ``calibrate``), the directions the numbers cannot determine (``flat``), and
every claim classified as reproduced, explained or a contradiction (``classify``)."""
