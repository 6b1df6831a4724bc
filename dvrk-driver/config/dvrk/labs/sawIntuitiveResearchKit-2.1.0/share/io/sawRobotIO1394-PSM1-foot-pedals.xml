<?xml version="1.0" encoding="utf-8"?>
<Config Version="4">
   <DigitalIn BitID="3" BoardID="6" Debounce="0.05" Name="Head" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="0" BoardID="7" Debounce="0.20" Name="Clutch" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="1" BoardID="7" Debounce="0.05" Name="Cam-" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="2" BoardID="7" Debounce="0.05" Name="Cam+" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="3" BoardID="7" Debounce="0.20" Name="Coag" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="4" BoardID="7" Debounce="0.20" Name="Camera" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="5" BoardID="7" Debounce="0.20" Name="BiCoag" Pressed="1" Trigger="all"/>
</Config>
