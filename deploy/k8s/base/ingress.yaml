# The case at https://HOST/case/CASE/ (the browser viewer, and the WebSocket at the same path),
# through ingress-nginx: TLS at the ingress, sockets kept open for a meeting's length. The
# server answers /healthz, /readyz and /metrics only to requests that did not come through a
# proxy, so they are not public here.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: lensroom
  annotations:
    nginx.ingress.kubernetes.io/use-regex: "true"
    nginx.ingress.kubernetes.io/rewrite-target: /$2
    nginx.ingress.kubernetes.io/proxy-read-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-buffering: "off"
    nginx.ingress.kubernetes.io/proxy-body-size: "1m"
spec:
  ingressClassName: nginx
  tls:
    - hosts: [lensroom.hospital.example]
      secretName: lensroom-tls
  rules:
    - host: lensroom.hospital.example
      http:
        paths:
          - path: /case/CASE(/|$)(.*)
            pathType: ImplementationSpecific
            backend:
              service:
                name: lensroom
                port:
                  name: http
